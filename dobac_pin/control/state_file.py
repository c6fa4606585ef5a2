"""A controller's learned state as a file: saved at the end of a run, loaded to start one.

Any controller's state is its flat state buffer ``X`` (:mod:`.layout`): the law's part
(the last tick's diagnostics and scratch) and its own named fields, e.g. for Controllers 1
and 2 the actor's and the critic's weights, the observer's ``h`` and the estimator's
``x2_hat``. A :class:`ControllerState` is a copy of all of it, with the controller's
parameters ``P`` by field, and everything needed to tell whether it fits another
controller: the controller's name and class, the arm's name and joint names, a
fingerprint of the nominal model's kinematics and inertias (:func:`model_fingerprint`),
the config, the layouts of ``P`` and ``X`` (the RBF layers' sizes), and the parameters
themselves (the RBF centres and widths, the gains, the effort limits, the home pose).

The file is a NumPy ``.npz`` archive of plain float arrays and ``header``, a JSON text:

    header              {"format", "version", "controller", "class", "robot",
                         "joint_names", "nq", "nv", "model", "config", "params_layout",
                         "state_layout", "learned_state", "learned_params", "time",
                         "meta", "checksum"}
    law_params          the law's part of P (gains, period, effort limits, home pose)
    law_state           the law's part of X (out and scratch)
    params.NAME         each field of the controller's own parameters (its layout's shape)
    state.NAME          each field of its own state

No array is an object array (the loader refuses pickles: ``allow_pickle=False``), and
``checksum`` (SHA-256 of the header's canonical JSON without the checksum, then every
array's name, shape and bytes) tells a damaged or edited file from a good one: an edited
header as well as an edited array. Every value is finite but the effort limits (+inf: a
joint without a limit, or ``torque_limits=False``): a NaN, an infinite weight or state, or
a state too large to square (its norms would overflow) is a diverged run, never saved and
refused at load (:func:`unsaveable`). Version 1 files (the checksum did not cover the
header) are refused. A state is loaded into a controller built for the run
(:meth:`ControllerState.apply`) after :meth:`~ControllerState.check_fits`: another
controller, arm, nominal model, config or RBF layout raises
:class:`~dobac_pin.exceptions.StateMismatchError` naming what differs; a file that is not a
state or is damaged raises :class:`~dobac_pin.exceptions.StateFileError`.

The parameters a state brings (the controller's ``learned_params``: Controllers 1 and 2's
actor input normalisation) are written into the controller it is loaded into: the weights
are a function of the normalised input and mean nothing under another normalisation, so a
state trained on one reference and run on another keeps the training's normalisation.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .._validation import is_bool
from ..exceptions import ConfigError, StateFileError, StateMismatchError, shown
from ..io import FileProblem, npz_members, read_checked, write_atomic
from .base import TrackingController
from .layout import LAW_LIMIT, N_LAW_SCALARS, law_params_size, law_state_size

FORMAT = "dobac-pin controller state"
VERSION = 2  # of the file's layout (2: the checksum covers the header)
PARTS = ("all", "learned")  # what apply() writes: every state, or the learned fields only
# The law's parameters (law_params), by entry: its scalars, then its rows of nv.
LAW_SCALAR_NAMES = ("k1", "k2", "dt", "torque limited")
LAW_ROW_NAMES = ("effort limits", "home configuration")


def model_fingerprint(model: pin.Model) -> str:
    """SHA-256 (hex) of a model's kinematics and inertias: every joint's type and
    placement, every body's mass, centre of mass and rotational inertia, nq and nv. Two
    loads of one URDF give the same; a changed link, payload or nominal error does not."""
    digest = hashlib.sha256(f"{model.nq} {model.nv} {model.njoints}".encode())
    for j in range(1, model.njoints):
        digest.update(model.joints[j].shortname().encode())
        inertia = model.inertias[j]
        for a in (
            model.jointPlacements[j].homogeneous,
            inertia.mass,
            inertia.lever,
            inertia.inertia,
        ):
            digest.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return digest.hexdigest()


def config_record(config) -> dict:
    """The config as plain JSON data (a dataclass's fields, nested ones as objects)."""
    return json.loads(json.dumps(dataclasses.asdict(config)))


def _flat(record: Mapping, prefix: str = "") -> dict:
    out = {}
    for key, value in record.items():
        if isinstance(value, Mapping):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _layout_record(layout) -> list:
    return [[name, list(shape)] for name, shape in zip(layout.names, layout.shapes, strict=True)]


# A state's values above this [-] would overflow the tick's norms (||W||^2): a diverged run.
STATE_BOUND = float(np.sqrt(np.finfo(float).max))


def unsaveable(arrays: Mapping[str, np.ndarray], nv: int) -> str | None:
    """Why a state's ``arrays`` (by their names in the file) are not a state worth saving
    or loading, or None: a NaN anywhere, an infinity anywhere but +inf in the law's
    effort limits (a joint without a limit is legitimate), or a state (``law_state``,
    ``state.*``) of magnitude over :data:`STATE_BOUND`: all of them a diverged run."""
    bad = []
    for name, a in arrays.items():
        a = np.asarray(a, dtype=float)
        allowed = np.zeros(a.shape, dtype=bool)  # where +inf is a legitimate value
        if name == "law_params":
            o = N_LAW_SCALARS + LAW_LIMIT * nv
            allowed[o : o + nv] = True
        ok = np.isfinite(a) | (allowed & (a == np.inf))
        if name == "law_state" or name.startswith("state."):
            ok &= np.abs(a) <= STATE_BOUND
        if not ok.all():
            bad.append(name)
    if not bad:
        return None
    return (
        f"{', '.join(bad)} {'is' if len(bad) == 1 else 'are'} not finite (NaN, an "
        "infinity other than an effort limit of +inf, or a state over "
        f"{STATE_BOUND:.3g}: the run diverged)"
    )


def _canonical(header: Mapping) -> bytes:
    """The header without its checksum as canonical JSON (sorted keys, no spaces)."""
    plain = {k: v for k, v in header.items() if k != "checksum"}
    return json.dumps(plain, sort_keys=True, separators=(",", ":")).encode()


def _checksum(header: Mapping, arrays: Mapping[str, np.ndarray]) -> str:
    digest = hashlib.sha256(_canonical(header))
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name], dtype=float)
        digest.update(f"{name} {a.shape}".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


@dataclass(frozen=True)
class ControllerState:
    """A copy of a controller's state buffer by field, its parameters by field and the
    facts that say what it fits (``header``, the file's JSON header without its checksum).

    ``source`` names where it came from (a file's path), for the messages.
    """

    header: dict
    law_params: np.ndarray
    law_state: np.ndarray
    params: dict[str, np.ndarray]
    state: dict[str, np.ndarray]
    source: str = field(default="the controller state", compare=False)

    # --- taking one ------------------------------------------------------------------
    @classmethod
    def of(
        cls, controller: TrackingController, time: float | None = None, meta: Mapping | None = None
    ) -> ControllerState:
        """A copy of ``controller``'s state as it is now (``time`` [s]: where its run
        stopped, if known; ``meta``: JSON data to keep with it, e.g. what it was trained on)."""
        nv = controller.nv
        hp, hx = int(law_params_size(nv)), int(law_state_size(nv))
        params = {
            name: np.array(controller.own_params(name), dtype=float)
            for name in controller.params_layout.names
        }
        state = {
            name: np.array(controller.own_state(name), dtype=float)
            for name in controller.state_layout.names
        }
        header = {
            "format": FORMAT,
            "version": VERSION,
            "controller": controller.name,
            "class": type(controller).__name__,
            "robot": controller.arm.name,
            "joint_names": list(controller.arm.joint_names),
            "nq": controller.arm.nq,
            "nv": nv,
            "model": model_fingerprint(controller.model),
            "config": {
                "law": config_record(controller.law),
                "gains": config_record(controller.gains),
            },
            "params_layout": _layout_record(controller.params_layout),
            "state_layout": _layout_record(controller.state_layout),
            "learned_state": list(controller.learned_state),
            "learned_params": list(controller.learned_params),
            "time": None if time is None else float(time),
            "meta": dict(meta or {}),
        }
        return cls(
            header,
            np.array(controller.P[:hp], dtype=float),
            np.array(controller.X[:hx], dtype=float),
            params,
            state,
        )

    # --- what it is ------------------------------------------------------------------
    @property
    def controller(self) -> str:
        """The name of the controller it is the state of (``controller1``...)."""
        return str(self.header["controller"])

    @property
    def robot(self) -> str:
        return str(self.header["robot"])

    @property
    def time(self) -> float | None:
        """Where the run it was taken from stopped [s], if it was recorded."""
        return self.header.get("time")

    @property
    def meta(self) -> dict:
        return dict(self.header.get("meta") or {})

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array of the file, by its name in the file."""
        out = {"law_params": self.law_params, "law_state": self.law_state}
        out.update({f"params.{k}": v for k, v in self.params.items()})
        out.update({f"state.{k}": v for k, v in self.state.items()})
        return out

    def problem(self) -> str | None:
        """Why this state cannot be saved (:func:`unsaveable`: the run diverged), or None."""
        return unsaveable(self.arrays(), int(self.header["nv"]))

    # --- the file --------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the state to ``path`` (.npz, compressed), atomically; a state that is not
        worth saving (:meth:`problem`: the run diverged) is refused (ConfigError) and
        nothing is written."""
        arrays = self.arrays()
        problem = self.problem()
        if problem is not None:
            raise ConfigError("state", self.controller, f"cannot be saved: {problem}")
        header = json.loads(json.dumps(self.header))  # as it will be read back
        text = json.dumps({**header, "checksum": _checksum(header, arrays)})
        return write_atomic(path, lambda f: np.savez_compressed(f, header=text, **arrays))

    @classmethod
    def load(cls, path: str | Path, like: TrackingController | None = None) -> ControllerState:
        """The state saved at ``path``, checked whole (its header, every array's dtype and
        shape against the layouts it names, the checksum) before use; a
        :class:`~dobac_pin.exceptions.StateFileError` saying what is wrong otherwise.

        Before a byte of its arrays is read, the archive's uncompressed sizes are held to
        the memory budget and every array's declared shape to the layouts its header
        names; with ``like`` (the controller it is to be loaded into), the header is also
        held to that controller (:meth:`check_fits`'s checks of the controller, arm,
        joints, model, config and layouts: a :class:`StateMismatchError`), so that a
        state of another controller is refused before its arrays are read."""
        header, arrays = read_checked(
            path,
            lambda p: _read(p, like),
            StateFileError,
            "no file at this path",
            _HINT,
        )
        params = {n: arrays[f"params.{n}"] for n, _ in header["params_layout"]}
        state = {n: arrays[f"state.{n}"] for n, _ in header["state_layout"]}
        header = {k: v for k, v in header.items() if k != "checksum"}
        return cls(header, arrays["law_params"], arrays["law_state"], params, state, str(path))

    # --- into a controller -----------------------------------------------------------
    def check_fits(self, controller: TrackingController) -> None:
        """Refuse (:class:`~dobac_pin.exceptions.StateMismatchError`, naming what differs)
        a controller this state does not fit: another controller, arm, joints, nominal
        model, config (the RBF layers among it), layout or parameters. The parameters the
        state brings (``learned_params``) may differ: they are the state's."""
        mine = ControllerState.of(controller)
        _check_header_fits(self.header, mine.header, self.source)
        try:
            controller.check_learned_params({n: self.params[n] for n in controller.learned_params})
        except ConfigError as exc:
            reason = f"its learned parameter {exc}"
            raise StateFileError(self.source, reason) from None

        def refuse(what: str, a, b):
            raise StateMismatchError(self.source, what, a, b)

        nv = controller.nv
        for k, value in enumerate(self.law_params):
            if not _same(value, mine.law_params[k]):
                if k < N_LAW_SCALARS:
                    name, j = LAW_SCALAR_NAMES[k], None
                else:
                    row, j = divmod(k - N_LAW_SCALARS, nv)
                    name = f"{LAW_ROW_NAMES[row]} of {controller.arm.joint_names[j]}"
                refuse(f"the law's {name}", float(value), float(mine.law_params[k]))
        for name, value in self.params.items():
            if name not in controller.learned_params and not _same(value, mine.params[name]):
                refuse(f"the parameter {name}", value.tolist(), mine.params[name].tolist())

    def apply(self, controller: TrackingController, part: str = "all") -> None:
        """Load the state into ``controller`` after :meth:`check_fits`: its learned
        parameters (the actor's input normalisation) and ``part`` of its state, ``"all"``
        (every field, to continue a run where it stopped: simulate with ``keep="all"``)
        or ``"learned"`` (the learned weights only, the observers and estimators left as
        they are: a run with ``keep="learned"`` restarts them)."""
        if part not in PARTS:
            raise ConfigError("part", part, f"must be one of {', '.join(PARTS)}")
        self.check_fits(controller)
        controller.set_learned_params({n: self.params[n] for n in controller.learned_params})
        names = controller.state_layout.names if part == "all" else controller.learned_state
        if part == "all":
            controller.X[: self.law_state.shape[0]] = self.law_state
        for name in names:
            controller.own_state(name)[...] = self.state[name]


def _check_header_fits(saved: Mapping, here: Mapping, source: str) -> None:
    """The header part of :meth:`ControllerState.check_fits`: ``saved`` (a state's header)
    against ``here`` (the header of the controller's own state), a
    :class:`StateMismatchError` naming the first difference."""

    def refuse(what: str, a, b):
        raise StateMismatchError(source, what, a, b)

    for key, what in (
        ("controller", "the controller"),
        ("class", "the controller class"),
        ("robot", "the arm"),
        ("joint_names", "the joints"),
        ("model", "the nominal model's fingerprint (kinematics and inertias)"),
    ):
        if saved[key] != here[key]:
            refuse(what, saved[key], here[key])
    old, new = _flat(saved["config"]), _flat(here["config"])
    for key in sorted(set(old) | set(new)):
        if old.get(key) != new.get(key):
            refuse(f"the config's {key}", old.get(key), new.get(key))
    for key in ("params_layout", "state_layout"):
        if saved[key] != here[key]:
            refuse(f"the {key.replace('_', ' ')}", saved[key], here[key])


def _same(a, b) -> bool:
    return bool(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True))


_HINT = "give a .npz written by --save-state or ControllerState.save"


class _Bad(FileProblem):
    """What is wrong with a file (turned into a StateFileError naming the file)."""


# The header's fields and what each must be.
_STRINGS = (
    "a list of strings",
    lambda x: isinstance(x, list) and all(isinstance(s, str) for s in x),
)
_HEADER = {
    "controller": ("a string", lambda x: isinstance(x, str)),
    "class": ("a string", lambda x: isinstance(x, str)),
    "robot": ("a string", lambda x: isinstance(x, str)),
    "joint_names": _STRINGS,
    "nq": ("an integer >= 1", lambda x: isinstance(x, int) and not is_bool(x) and x >= 1),
    "nv": ("an integer >= 1", lambda x: isinstance(x, int) and not is_bool(x) and x >= 1),
    "model": ("a fingerprint", lambda x: isinstance(x, str)),
    "config": ("a JSON object", lambda x: isinstance(x, dict)),
    "params_layout": ("a layout", lambda x: _is_layout(x)),
    "state_layout": ("a layout", lambda x: _is_layout(x)),
    "learned_state": _STRINGS,
    "learned_params": _STRINGS,
    "time": (
        "null or a finite number",
        lambda x: x is None or (isinstance(x, int | float) and not is_bool(x) and math.isfinite(x)),
    ),
    "meta": ("a JSON object", lambda x: isinstance(x, dict)),
    "checksum": ("a checksum", lambda x: isinstance(x, str)),
}


def _is_layout(x) -> bool:
    return isinstance(x, list) and all(
        isinstance(f, list)
        and len(f) == 2
        and isinstance(f[0], str)
        and isinstance(f[1], list)
        and all(isinstance(n, int) and not is_bool(n) and n >= 0 for n in f[1])
        for f in x
    )


def _header(z) -> dict:
    if "header" not in z.files:
        raise _Bad("it has no header (not a controller state: a result file, or another .npz)")
    raw = z["header"]
    if not (raw.ndim == 0 and raw.dtype.kind == "U"):
        raise _Bad("its header is not a JSON text")
    try:
        header = json.loads(str(raw))
    except ValueError as exc:
        raise _Bad(f"its header is not valid JSON ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        if isinstance(header, dict) and isinstance(header.get("format"), int):  # a result's
            raise _Bad(
                "it is a run's result file, not a controller state (write one with "
                "--save-state, or ControllerState.save)"
            )
        raise _Bad(f"its header does not say format {shown(FORMAT)}")
    if header.get("version") == 1:
        raise _Bad(
            f"it has version 1, whose checksum did not cover the header; this "
            f"dobac_pin reads version {VERSION} only: save the state again"
        )
    if header.get("version") != VERSION:
        raise _Bad(
            f"it has version {shown(header.get('version'))}; this dobac_pin reads version {VERSION}"
        )
    for key, (kind, ok) in _HEADER.items():
        if key not in header:
            raise _Bad(f"its header has no {shown(key)}")
        if not ok(header[key]):
            raise _Bad(f"its header's {shown(key)} is {shown(header[key])}, not {kind}")
    if len(header["joint_names"]) != header["nv"]:
        raise _Bad(f"it names {len(header['joint_names'])} joints for nv = {header['nv']}")
    return header


#: The most bytes a state's header (its JSON text, as numpy stores it) may have.
MAX_HEADER_BYTES = 16 * 2**20


def _read_header(members: Mapping, z) -> dict:
    """The checked header of a state (open as ``z``; ``members``: what its archive
    declares of every array, :func:`~dobac_pin.io.npz_members`), no array data read."""
    declared = members.get("header")
    if "header" in z.files and declared is None:
        raise _Bad("its header is not an .npy array")
    if declared is not None and (declared.shape != () or declared.nbytes > MAX_HEADER_BYTES):
        raise _Bad(
            f"its header is {declared.dtype} of shape {declared.shape} ({declared.nbytes:,} "
            f"bytes), not one JSON text of at most {MAX_HEADER_BYTES >> 20} MiB"
        )
    return _header(z)


def read_header(path: str | Path) -> dict:
    """The checked header of the state file at ``path``, read without its arrays (what a
    state says it is the state of, e.g. ``header["controller"]``); a StateFileError."""

    def read(p: Path) -> dict:
        if p.stat().st_size == 0:
            raise _Bad("the file is empty (0 bytes)")
        members = npz_members(p)  # the zip's sizes and the .npy headers, no data read
        with np.load(p, allow_pickle=False) as z:
            return _read_header(members, z)

    return read_checked(path, read, StateFileError, "no file at this path", _HINT)


def _read(path: Path, like: TrackingController | None = None) -> tuple[dict, dict[str, np.ndarray]]:
    if path.stat().st_size == 0:
        raise _Bad("the file is empty (0 bytes)")
    members = npz_members(path)  # the zip's sizes and the .npy headers, no data read
    with np.load(path, allow_pickle=False) as z:
        header = _read_header(members, z)
        nv = header["nv"]
        want = {
            "law_params": (int(law_params_size(nv)),),
            "law_state": (int(law_state_size(nv)),),
        }
        for kind in ("params", "state"):
            want.update({f"{kind}.{n}": tuple(s) for n, s in header[f"{kind}_layout"]})
        missing = [name for name in want if name not in members]
        if missing:
            raise _Bad(f"it misses the arrays {', '.join(missing)}")
        for name, shape in want.items():  # as declared, before any data is read
            a = members[name]
            if a.dtype != np.float64 or a.shape != shape:
                raise _Bad(
                    f"its {shown(name)} is {a.dtype} of shape {a.shape}, not float64 of {shape}"
                )
        if like is not None:
            _check_header_fits(header, ControllerState.of(like).header, str(path))
        arrays = {name: z[name] for name in want}
    if _checksum(header, arrays) != header["checksum"]:
        raise _Bad("its header and arrays do not match its checksum (damaged or edited)")
    problem = unsaveable(arrays, nv)
    if problem is not None:
        raise _Bad(f"its {problem}")
    return header, arrays
