"""The typed record of one closed-loop run, built in one place, saved to and loaded from
``.npz`` losslessly."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .._validation import check_count
from ..control.layout import OutLayout
from ..exceptions import ConfigError, DivergenceError
from ..model.arm import Arm
from . import result_file
from .result_file import ARRAYS, FORMAT, OPTIONAL

SAVE_INTERVAL = 5e-3  # [s] between the samples a run's file keeps by default (see save)


def default_save_every(dt: float) -> int:
    """The decimation of a saved file by default: every k-th sample, k the most that keeps
    the samples at most :data:`SAVE_INTERVAL` apart (10 at the paper's 0.5 ms), at least 1."""
    return max(1, int(SAVE_INTERVAL / dt + 1e-9)) if dt > 0 else 1


@dataclass
class SimulationResult:
    """One run, sampled at the recorded ticks t[k] (every control tick unless the run
    kept every k-th: ``meta["record_every"]``; a file saved with every k-th of those
    samples loads with ``meta["saved_every"]`` = k, see :meth:`save`).

    ``q``, ``v`` are the true state at t[k]; ``tau`` is the torque the plant applied
    over the tick (saturated at its actuators' limits, and lagging the command when the
    run's drives lag: :class:`~dobac_pin.plant.sensors.SensorConfig`); ``u`` is the
    controller's command at the tick (saturated at its effort limits: without a lag and
    with the plant's limits the controller's, ``u`` equals ``tau``);
    ``z1`` = q - q_ref in tangent coordinates (the paper's tracking error);
    ``lumped_true`` = v' - M^-1 tau at t[k]
    (the ground truth of f + d, with M the controller's nominal model); ``lumped_hat`` =
    the controller's estimate (f_hat + xi_hat). ``divergence`` holds the facts of a run
    that left the admissible region (it then ends at that tick), else None.

    Attributes:
        t: The sample times [s], shape (n,).
        q: The true configuration at each sample, (n, nq).
        v: The true velocity [rad/s or m/s], (n, nv).
        tau: The torque the plant applied over each tick [N m or N], (n, nv).
        q_ref: The reference configuration, (n, nq).
        s_ref: The reference as a tangent vector about the home configuration, (n, nv).
        v_ref: The reference's velocity, (n, nv).
        a_ref: The reference's acceleration, (n, nv).
        z1: The tracking error q - q_ref in tangent coordinates [rad or m], (n, nv).
        lumped_true: The ground truth of f + d, v' - M^-1 tau [rad/s^2], (n, nv).
        lumped_hat: The controller's estimate of it, f_hat + xi_hat, (n, nv).
        f_hat: The actor's (learned) part of the estimate, (n, nv).
        xi_hat: Every other part of the estimate (observer, model), (n, nv).
        value: The critic's value V_hat, (n,).
        wa_norm: The Frobenius norm of the actor's weights, (n,).
        wc_norm: The norm of the critic's weights, (n,).
        saturated: Whether the torque was clipped at the tick, (n,) bool.
        u: The controller's command [N m or N], (n, nv); None given: ``tau``.
        q_m: What the controller measured of q (delayed, quantised, filtered by the
            sensor model), (n, nq); None unless the run kept it
            (:class:`~dobac_pin.sim.SimOptions` ``keep_measured`` with a sensor model).
        v_m: What it measured of v, (n, nv), or None with ``q_m``.
        controller: The controller's name.
        robot: The arm's name.
        dt: The time between samples [s].
        joint_names: The joints' names, in velocity order.
        meta: The run's facts (``ticks``, ``control_dt``, ``duration``, the arm's source).
        divergence: Where and how the run diverged, or None.
    """

    t: np.ndarray  # (n,) [s]
    q: np.ndarray  # (n, nq)
    v: np.ndarray  # (n, nv) [rad/s]
    tau: np.ndarray  # (n, nv) [N m] applied by the plant
    q_ref: np.ndarray  # (n, nq) reference configuration
    s_ref: np.ndarray  # (n, nv) the same as a tangent vector about the home configuration
    v_ref: np.ndarray  # (n, nv)
    a_ref: np.ndarray  # (n, nv)
    z1: np.ndarray  # (n, nv) [rad] tracking error q - q_ref
    lumped_true: np.ndarray  # (n, nv) [rad/s^2]
    lumped_hat: np.ndarray  # (n, nv)
    f_hat: np.ndarray  # (n, nv)
    xi_hat: np.ndarray  # (n, nv)
    value: np.ndarray  # (n,) critic value V_hat
    wa_norm: np.ndarray  # (n,) Frobenius norm of the actor weights
    wc_norm: np.ndarray  # (n,) norm of the critic weights
    saturated: np.ndarray  # (n,) bool: the torque was clipped at this tick
    u: np.ndarray | None = None  # (n, nv) [N m] commanded by the controller (None: tau)
    q_m: np.ndarray | None = None  # (n, nq) measured (kept with keep_measured), or None
    v_m: np.ndarray | None = None  # (n, nv) measured, or None
    controller: str = ""
    robot: str = ""
    dt: float = 0.0  # [s] between recorded samples
    joint_names: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict)
    divergence: dict | None = None

    def __post_init__(self) -> None:
        if self.u is None:  # a result put together without its command: the applied torque
            self.u = np.array(self.tau, dtype=float, copy=True)

    def _series(self) -> tuple[str, ...]:
        """The names of the series this result holds (the measured ones when kept)."""
        return (*ARRAYS, *(n for n in OPTIONAL if getattr(self, n) is not None))

    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_m, v_m): what the controller measured, or the true (q, v) when the run
        did not keep it (a run without a sensor model measures the true state)."""
        if self.q_m is None or self.v_m is None:
            return self.q, self.v
        return self.q_m, self.v_m

    @property
    def n(self) -> int:
        return len(self.t)

    @property
    def nv(self) -> int:
        return self.v.shape[1]

    @property
    def duration(self) -> float:
        """The simulated time [s]: the control ticks run times the control period (to the
        divergence, for a run that diverged), or, for a result that does not record
        them, the last sample's time plus the sample spacing."""
        if not self.n:
            return 0.0
        ticks, control_dt = self.meta.get("ticks"), self.meta.get("control_dt")
        if ticks is not None and control_dt is not None:
            return float(ticks * control_dt)
        return float(self.t[-1] + self.dt)

    @property
    def start(self) -> float:
        """The time the run started at [s]: 0, or ``meta["t0"]`` for a run that continued
        another (simulate's ``t0``); it ends at ``start + duration``."""
        return float(self.meta.get("t0", 0.0))

    @property
    def diverged(self) -> bool:
        return self.divergence is not None

    def raise_if_diverged(self) -> SimulationResult:
        """Raise :class:`DivergenceError` (carrying this result) if the run diverged."""
        if self.divergence is not None:
            raise DivergenceError.from_record(self.divergence, result=self)
        return self

    def truncated(self, n: int) -> SimulationResult:
        """The first n samples (a run that ends at the last of them)."""
        series = self._series()
        kw = {name: getattr(self, name)[:n] for name in series}
        rest = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in series}
        rest["meta"] = {k: v for k, v in self.meta.items() if k != "ticks"}
        return SimulationResult(**kw, **rest)

    @property
    def saved_every(self) -> int:
        """1, or k for a result decimated to every k-th sample (:meth:`decimated`, a
        file written by :meth:`save` with ``every=k``)."""
        return int(self.meta.get("saved_every", 1))

    def decimated(self, every: int) -> SimulationResult:
        """Every ``every``-th sample (the first, then one per ``every`` x ``dt``), with
        ``meta["saved_every"]`` multiplied by ``every``; the run's facts (``ticks``,
        ``duration``, ``divergence``) are kept. Indices recomputed from it approximate
        those of the full run (a maximum over fewer samples can only be smaller)."""
        every = check_count("every", every)
        if every == 1:
            return self
        series = self._series()
        kw = {name: getattr(self, name)[::every].copy() for name in series}
        rest = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in series}
        rest["dt"] = self.dt * every
        rest["meta"] = {**self.meta, "saved_every": self.saved_every * every}
        return SimulationResult(**kw, **rest)

    def save(self, path: str | Path, every: int | None = 1) -> Path:
        """Write the arrays and the metadata to ``path`` (.npz, compressed), atomically.

        ``every`` = 1 (default) writes every sample: :meth:`load` gives this result back
        bit for bit. ``every`` = k writes :meth:`decimated` (k) (the file's meta says
        ``saved_every``); None: the default of the runs' files, samples about
        :data:`SAVE_INTERVAL` apart (:func:`default_save_every`). A result that would
        not load back is refused (ConfigError) and nothing is written.
        """
        every = default_save_every(self.dt) if every is None else check_count("every", every)
        kept = self.decimated(every)
        header = {
            "controller": kept.controller,
            "robot": kept.robot,
            "dt": kept.dt,
            "joint_names": list(kept.joint_names),
            "meta": kept.meta,
            "format": FORMAT,
            "divergence": kept.divergence,
        }
        arrays = {name: getattr(kept, name) for name in kept._series()}

        def refuse(reason: str) -> ConfigError:
            return ConfigError("result", kept.controller or "run", f"cannot be saved: {reason}")

        return result_file.write(path, header, arrays, refuse)

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """The result saved at ``path``, checked whole before use (see
        :mod:`dobac_pin.sim.result_file`): a damaged, foreign or inconsistent file raises
        :class:`~dobac_pin.exceptions.ResultFileError` saying what is wrong."""
        header, arrays = result_file.read(path)
        return cls(
            **arrays,
            controller=header["controller"],
            robot=header["robot"],
            dt=float(header["dt"]),
            joint_names=tuple(header["joint_names"]),
            meta=header["meta"],
            divergence=header.get("divergence"),
        )


def log_layout(nq: int, nv: int, n_out: int) -> dict[str, slice]:
    """Columns of a run's log, one row per recorded tick: the state at the tick, the
    applied torque, the controller's ``out`` and the true f + d."""
    sizes = (("q", nq), ("v", nv), ("tau", nv), ("out", n_out), ("lumped_true", nv))
    slices, o = {}, 0
    for name, size in sizes:
        slices[name] = slice(o, o + size)
        o += size
    return slices


def log_width(nq: int, nv: int, n_out: int) -> int:
    """The length of a log row (see :func:`log_layout`)."""
    return log_layout(nq, nv, n_out)["lumped_true"].stop


def build_result(
    arm: Arm,
    controller: str,
    t: np.ndarray,
    reference: tuple[np.ndarray, np.ndarray, np.ndarray],
    log: np.ndarray,
    dt: float,
    meta: dict,
    divergence: dict | None = None,
    sensed: bool = False,
    measured: tuple[np.ndarray, np.ndarray] | None = None,
) -> SimulationResult:
    """The one result builder: a run's recorded log rows (see :func:`log_layout`) and the
    reference at the same ticks (s, s', s'') into a :class:`SimulationResult`.

    ``z1`` is the arm's true tracking error. Without a sensor model it is the error the
    controller computed (its out, the same number); with one (``sensed``) the controller
    saw a delayed, quantised, noisy error (or, with a correction through the hook, its
    error about another reference than the task's), so the true one is computed here from the
    logged true q, with the controller's own arithmetic: (q - q_home) - s on R^n,
    Pinocchio's difference from the reference's configuration otherwise. ``measured``:
    the (q_m, v_m) the controller read at the same ticks, kept in the result (copies)."""
    nq, nv, k = arm.nq, arm.nv, len(t)
    out_layout = OutLayout(nv)
    cols = log_layout(nq, nv, out_layout.size)
    S, SD, SDD = (np.asarray(x[:k], dtype=float) for x in reference)
    out = out_layout.columns(log[:k, cols["out"]])
    if arm.vector_space:
        q_ref = arm.q_home + S
    else:
        q_ref = np.array([arm.configuration(s) for s in S]).reshape(k, nq)
    tau = log[:k, cols["tau"]].copy()
    f_hat, xi_hat = out["f_hat"].copy(), out["xi_hat"].copy()
    q = log[:k, cols["q"]]
    if not sensed:
        z1 = out["z1"].copy()
    elif arm.vector_space:
        z1 = (q - arm.q_home) - S
    else:
        z1 = np.array([arm.difference(r, x) for r, x in zip(q_ref, q, strict=True)]).reshape(k, nv)
    return SimulationResult(
        t=np.asarray(t, dtype=float).copy(),
        q=log[:k, cols["q"]].copy(),
        v=log[:k, cols["v"]].copy(),
        tau=tau,
        u=out["u"].copy(),
        q_ref=q_ref,
        s_ref=S.copy(),
        v_ref=SD.copy(),
        a_ref=SDD.copy(),
        z1=z1,
        lumped_true=log[:k, cols["lumped_true"]].copy(),
        lumped_hat=f_hat + xi_hat,
        f_hat=f_hat,
        xi_hat=xi_hat,
        value=out["value"].copy(),
        wa_norm=out["wa_norm"].copy(),
        wc_norm=out["wc_norm"].copy(),
        saturated=np.any(tau != out["u_demand"], axis=1),
        q_m=None if measured is None else np.array(measured[0][:k], dtype=float),
        v_m=None if measured is None else np.array(measured[1][:k], dtype=float),
        controller=controller,
        robot=arm.name,
        dt=float(dt),
        joint_names=tuple(arm.joint_names),
        meta=dict(meta),
        divergence=divergence,
    )
