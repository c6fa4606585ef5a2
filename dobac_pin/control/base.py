"""The one extension point for controllers: the tracking law with the estimate a subclass
supplies, all of it compiled.

A controller is two flat arrays and one compiled step:

- its parameters ``P`` = [the law's | its own | derived], packed once at construction
  (``derived``: what its step reads in another arrangement than its own parameters',
  computed from them, e.g. a matrix transposed; at the end of P, not saved with a state);
- its state ``X`` = [out | the law's scratch | its own | the feed-forward hook], advanced
  in place each tick (the hook's nv + 1 entries: a torque the law adds to its command,
  and whether it is on: :meth:`TrackingController.set_feedforward`);
- its ``kernel``: a module-level numba function of ``(P, X, q, v, s, s', s'', M)``
  composed from :func:`dobac_pin.control.law.begin`, the controller's estimate,
  :func:`dobac_pin.control.law.finish` and its learning.

``M`` is the nominal mass matrix (``pin.crba``'s upper triangle). A controller that needs
other model terms each tick (``terms_rows`` rows of nv; none for most) declares a
``terms`` field in its state, and :meth:`TrackingController.model_terms` writes them
there from Pinocchio before the kernel runs. The simulation loop calls the kernel directly,
so every controller runs on the same compiled path; :meth:`compute` is the same step for
a control loop of your own.

A new controller is one module (a subclass and its compiled estimate, learning and step)
plus its entry in :mod:`dobac_pin.control.registry`'s ``REGISTRY`` and its branch in the
registry's compiled dispatch ``controller_step`` (without the branch it still runs, through
its own kernel, on the slower stepper tick, and cannot batch). The simulation calls the
kernel, not :meth:`TrackingController.compute`: a subclass changes the kernel, never
``compute`` alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pinocchio as pin

from .._validation import real_array
from ..exceptions import ConfigError
from ..model.arm import Arm
from ..reference.base import ReferenceSample
from .config import LawConfig
from .gains import Gains
from .layout import (
    LAW_DT,
    LAW_K1,
    LAW_K2,
    LAW_LIMIT,
    LAW_LIMITED,
    LAW_QHOME,
    N_LAW_SCALARS,
    Layout,
    OutLayout,
    law_params_size,
    law_state_size,
)


@dataclass(frozen=True)
class Schedule:
    """What is added to a run's ticks, one row per tick: ``feedforward`` torques [N m]
    (n, nv) the law adds to its command, and ``correction`` (ds, ds', ds''), each (n, nv)
    or None, added to the reference the law tracks (s, s', s''); either may be None."""

    feedforward: np.ndarray | None = None
    correction: tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None] | None = None


def corrected(ref: ReferenceSample, correction, nv: int) -> ReferenceSample:
    """``ref`` plus a correction: an array of nv (to s) or a ReferenceSample (to each)."""
    if isinstance(correction, ReferenceSample):
        parts = (correction.s, correction.s_dot, correction.s_ddot)
    else:
        parts = (correction, None, None)
    out = []
    for base, add in zip((ref.s, ref.s_dot, ref.s_ddot), parts, strict=True):
        if add is None:
            out.append(base)
            continue
        add = real_array("correction", add)
        if add.shape != (nv,) or not np.all(np.isfinite(add)):
            raise ConfigError("correction", add, f"must be {nv} finite numbers")
        out.append(base + add)
    return ReferenceSample(*out)


class FixedAttribute:
    """An attribute set once, in ``__init__``; rebinding it raises (a data descriptor,
    so other attributes keep Python's fast assignment path)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name, self.slot = name, "_" + name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        return obj.__dict__[self.slot]

    def __set__(self, obj, value) -> None:
        if self.slot in obj.__dict__:
            raise AttributeError(
                f"{type(obj).__name__}.{self.name} is fixed at construction (the compiled "
                "step packs it); build a new controller, e.g. from gains.replace(...)"
            )
        obj.__dict__[self.slot] = value


class TrackingController:
    """The filtered-error law shared by every controller; subclasses give the estimate.

    Each tick leaves its diagnostics in ``out`` (:class:`dobac_pin.control.layout.OutLayout`:
    u, u_demand, f_hat, xi_hat, z1, V, |Wa|, |Wc|), which the simulation logs.

    The arm, the law's settings (``law``), the controller's gains (``gains``, of its
    class's ``gains_class``), the period and effort limits are fixed at construction (the
    compiled step packs them): rebinding one raises; build a new controller instead.
    """

    name: ClassVar[str] = "tracking"
    kernel: ClassVar = None  # the compiled step (a module-level numba function)
    terms_rows: ClassVar[int] = 0  # rows of model terms (its "terms" state field) per tick
    # The one Pinocchio algorithm model_terms writes into row 0 of terms, where that is all
    # it does ("nonLinearEffects" on the nominal model at the measured q, v): the compiled
    # tick loop (dobac_pin.sim.native) then calls it itself; None: it runs model_terms.
    terms_algorithm: ClassVar[str | None] = None
    # What the controller learns, kept from one run of a task to the next (restart, the
    # state file): fields of its own state (weights), and the fields of its own
    # parameters they are meaningless without (an input normalisation). Its other states
    # (observers, estimators) follow the plant and start again with each run.
    learned_state: ClassVar[tuple[str, ...]] = ()
    learned_params: ClassVar[tuple[str, ...]] = ()
    # Whether it learns between episodes from each episode's result (learn_episode: ILC),
    # which then keeps what the controller measured (SimOptions keep_measured).
    episodic: ClassVar[bool] = False
    gains_class: ClassVar[type[Gains]] = Gains  # the class of its gains (its module's)
    arm = FixedAttribute()
    law = FixedAttribute()
    gains = FixedAttribute()
    dt = FixedAttribute()
    nv = FixedAttribute()
    effort_limit = FixedAttribute()
    limited = FixedAttribute()
    P = FixedAttribute()  # the packed parameters (the compiled step only reads them)
    X = FixedAttribute()  # the state buffer, advanced in place by each tick

    def __init__(
        self,
        arm: Arm,
        law: LawConfig,
        gains: Gains | None = None,
        params: Layout | None = None,
        state: Layout | None = None,
        values: dict[str, np.ndarray | float] | None = None,
        derived: np.ndarray | None = None,
    ) -> None:
        if not isinstance(law, LawConfig):
            raise ConfigError("law", law, "must be a LawConfig")
        gains = self.gains_class() if gains is None else gains
        if type(gains) is not self.gains_class:
            raise ConfigError(
                "gains",
                gains,
                f"{self.name} takes {self.gains_class.__name__}, not {type(gains).__name__}",
            )
        self.arm = arm
        self.law = law
        self.gains = gains
        self.dt = law.dt
        self.nv = nv = arm.nv
        self.effort_limit = arm.effort_limits(law.torque_limits)
        self.limited = bool(np.isfinite(self.effort_limit).any())
        self.model, self.data = arm.model, arm.data  # the nominal model the law uses
        self.params_layout = params or Layout(())
        self.state_layout = state or Layout(())
        self.out_layout = OutLayout(nv)
        # P = [law scalars | law rows | own header | own parameters | derived]
        hp = int(law_params_size(nv))
        n_head = len(self.params_layout.names) + len(self.state_layout.names)
        derived = np.zeros(0) if derived is None else np.asarray(derived, dtype=float)
        P = np.zeros(hp + n_head + self.params_layout.size + derived.size)
        P[LAW_K1], P[LAW_K2], P[LAW_DT] = law.k1, law.k2, law.dt
        P[LAW_LIMITED] = 1.0 if self.limited else 0.0
        rows = P[N_LAW_SCALARS:hp].reshape(-1, nv)
        rows[LAW_LIMIT] = self.effort_limit
        # q - q_home are joint coordinates on a vector-space arm: the kernel computes z1
        # itself; otherwise compute() passes coordinates and a shifted s (q_home row 0).
        self.vector_space = arm.vector_space
        if self.vector_space:
            rows[LAW_QHOME] = arm.q_home
        self._own_params_at = hp + n_head  # where the own parameters start in P
        self._own_state_at = int(law_state_size(nv))  # and the own state in X
        n_p = len(self.params_layout.names)
        P[hp : hp + n_p] = self.params_layout.header(self._own_params_at)
        P[hp + n_p : hp + n_head] = self.state_layout.header(self._own_state_at)
        own = P[self._own_params_at :]
        for key, value in (values or {}).items():
            self.params_layout.view(own, key)[...] = value
        P[P.size - derived.size :] = derived
        self.P = P
        # X's tail: the feed-forward torque (nv) and its switch (law.feedforward_block)
        self.X = np.zeros(self._own_state_at + self.state_layout.size + nv + 1)
        self.M = np.eye(nv)
        self._bind()

    # --- the compiled step's arrays ----------------------------------------------------
    def own_params(self, name: str) -> np.ndarray:
        """Field ``name`` of the controller's own parameters (a read-only view)."""
        own = self.P[self._own_params_at :].view()
        own.flags.writeable = False
        return self.params_layout.view(own, name)

    def own_state(self, name: str) -> np.ndarray:
        """Field ``name`` of the controller's own state (a view into X)."""
        return self.state_layout.view(self.X[self._own_state_at :], name)

    def state_slice(self, name: str) -> slice:
        """Where field ``name`` of the controller's own state lies in X."""
        own = self.state_layout.slice(name)
        return slice(self._own_state_at + own.start, self._own_state_at + own.stop)

    def _bind(self) -> None:
        """Point ``out`` (and a subclass's components) at the state buffer."""
        self.out = self.X[: self.out_layout.size]
        self.feedforward = self.X[-self.nv - 1 : -1]  # [N m] (see set_feedforward)
        self.terms = self.own_state("terms") if self.terms_rows else None
        # What compute() reads every tick, in one plain attribute: each FixedAttribute
        # read is a Python call, a tenth of a microsecond of a 3 us step.
        self._tick = (
            type(self).kernel,
            self.P,
            self.X,
            self.model,
            self.data,
            self.out[: self.nv],
            bool(self.terms_rows),
            self.vector_space,
        )

    def __setstate__(self, state: dict) -> None:
        """After a deep copy or unpickling, point the views at the new buffer (their own
        copies would otherwise be detached from what the step updates)."""
        self.__dict__.update(state)
        self._bind()

    # --- running ---------------------------------------------------------------------
    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Start a run at (q, v): zero the diagnostics and switch the feed-forward off
        (subclasses reset their states)."""
        self.out[:] = 0.0
        self.set_feedforward(None)

    # --- the feed-forward hook ---------------------------------------------------------
    def set_feedforward(self, tau: np.ndarray | None) -> None:
        """The torque [N m] (nv) the law adds to its command from the next tick on, before
        its saturation (u_demand = M g u + tau, not part of g u: an observer reading g u
        sees it as a disturbance), until changed; None switches it off (the law's
        arithmetic then exactly that without a hook). A simulation sets it every tick
        from its table (:class:`~dobac_pin.sim.SimOptions` ``feedforward``, or the
        controller's own :meth:`schedule`)."""
        if tau is None:
            self.X[-self.nv - 1 :] = 0.0
            return
        tau = real_array("feedforward", tau)
        if tau.shape != (self.nv,) or not np.all(np.isfinite(tau)):
            raise ConfigError("feedforward", tau, f"must be {self.nv} finite torques [N m]")
        self.feedforward[:] = tau
        self.X[-1] = 1.0

    def schedule(self, first: int, n: int) -> Schedule | None:
        """What the controller itself adds to ticks ``first`` .. ``first + n - 1`` of the
        task (ticks counted from t = 0): a :class:`Schedule` of feed-forward torques and
        reference corrections, or None (every controller but a learning-control one such
        as ``ilc``, whose learned table it is). The simulation adds it to its own
        options' tables."""
        return None

    def learn_episode(self, result) -> None:
        """After an episode of a task (:func:`dobac_pin.studies.run_episodes`): learn
        from its result what the next episode uses (iterative learning control); nothing
        for a controller whose learning runs within the ticks."""

    def restart(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Start another run of the task at (q, v) with what was learned kept: the fields
        of ``learned_state`` as they are, every other state reset (:meth:`reset`)."""
        kept = [self.own_state(name).copy() for name in self.learned_state]
        self.reset(t, q, v)
        for name, value in zip(self.learned_state, kept, strict=True):
            self.own_state(name)[...] = value

    def set_learned_params(self, values: dict[str, np.ndarray]) -> None:
        """Write fields of ``learned_params`` into the packed parameters (a learned state
        brings them: its weights mean nothing under other ones); any other field is
        fixed at construction and refused."""
        own = self.P[self._own_params_at :]
        self.check_learned_params(values)
        for name, value in values.items():
            if name not in self.learned_params:
                raise ConfigError(
                    name,
                    "a parameter",
                    f"is fixed at construction (only "
                    f"{', '.join(self.learned_params) or 'none'} come with a "
                    "learned state)",
                )
            self.params_layout.view(own, name)[...] = value
        self._learned_params_set()

    def check_learned_params(self, values: dict[str, np.ndarray]) -> None:
        """Refuse (ConfigError) learned parameters this controller could not run with,
        by the rules its configuration's are held to (a learned state brings them)."""

    def _learned_params_set(self) -> None:
        """After :meth:`set_learned_params`: a subclass refreshes what mirrors them."""

    def model_terms(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
        """Write this tick's model terms into the ``terms`` state field the kernel reads,
        and return it (None for a controller that needs none: ``terms_rows`` = 0)."""
        return self.terms

    def check_plant(self, plant) -> None:
        """Refuse a plant this controller cannot run against (the oracle: another plant
        than the one it reads the truth of). The simulation calls it before a run."""

    def compute(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        ref: ReferenceSample,
        feedforward: np.ndarray | None = None,
        correction: ReferenceSample | np.ndarray | None = None,
    ) -> np.ndarray:
        """The torque to hold over [t, t + dt]; advances the internal states by dt.

        ``feedforward`` (nv torques [N m]) is added to the command this tick, before its
        saturation (:meth:`set_feedforward`; None: as set, off by default and after
        :meth:`reset`); ``correction`` is added to the reference the law tracks: an array
        (to s alone) or a :class:`ReferenceSample` (to s, s' and s'')."""
        if feedforward is not None:
            self.set_feedforward(feedforward)
        if correction is not None:
            ref = corrected(ref, correction, self.nv)
        kernel, P, X, model, data, u, terms, vector_space = self._tick
        M = self.M = pin.crba(model, data, q)  # upper triangle (see law.finish)
        if terms:
            self.model_terms(t, q, v)
        if vector_space:
            kernel(P, X, q, v, ref.s, ref.s_dot, ref.s_ddot, M)
        else:
            coords, s = self.shifted_reference(q, ref.s)
            kernel(P, X, coords, v, s, ref.s_dot, ref.s_ddot, M)
        return u.copy()

    def shifted_reference(self, q: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For an arm whose configuration space is not R^n: joint coordinates about home
        and a reference shifted so that the kernel's (coords - 0) - s is pin.difference's
        z1 (continuous joints are right across +-pi)."""
        arm = self.arm
        coords = arm.coordinates(q)
        z1 = arm.difference(arm.configuration(s), q)
        return coords, coords - z1

    # --- the last tick's diagnostics ---------------------------------------------------
    def _part(self, name: str) -> np.ndarray:
        return np.array(self.out[self.out_layout.slices[name]], copy=True)

    @property
    def u_demand(self) -> np.ndarray:
        """The command of the last tick before saturation."""
        return self._part("u_demand")

    @property
    def f_hat(self) -> np.ndarray:
        return self._part("f_hat")

    @property
    def xi_hat(self) -> np.ndarray:
        return self._part("xi_hat")

    @property
    def lumped_hat(self) -> np.ndarray:
        return self._part("f_hat") + self._part("xi_hat")

    @property
    def value(self) -> float:
        return float(self.out[self.out_layout.slices["value"]])

    def weight_norms(self) -> tuple[float, float]:
        s = self.out_layout.slices
        return float(self.out[s["wa_norm"]]), float(self.out[s["wc_norm"]])
