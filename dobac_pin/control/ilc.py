"""Iterative learning control (ILC): a table indexed by the task's time, learned from one
episode of a repeated task to the next and applied through the feed-forward hook
(:meth:`~dobac_pin.control.TrackingController.schedule`).

After episode j, with e_j[k] the tracking error the controller measured at tick k
(q_m - q_ref, aligned for the sensor's delay: see :func:`aligned_error`), the table of
episode j + 1 is

    through the reference (``ilc``, on linear ADRC):
        ds_{j+1} = Q( ds_j - gamma e_j[k + lead] )                 P-type, [rad]
    as a torque (``ilc_pd``, on the law alone):
        ff_{j+1} = Q( ff_j - gamma M(q_ref) (k1 k2 e_j + (k1 + k2) e_j') [k + lead] )
                                                                    PD-type, [N m]

with Q the zero-phase low-pass (a second-order Butterworth run forward and backward,
:func:`q_filter`) of cut-off ``cutoff`` [Hz] and gamma the learning gain. The reference
variant adds ds and its derivatives (taken from the filtered table) to the reference the
inner loop tracks; the torque variant's update is the law's own PD feedback torque (its
gains k1 k2 and k1 + k2), so that it learns the torque the feedback had to supply. On an
observer-based inner loop a torque table barely helps (the observer takes it for a
disturbance and cancels it); through the reference it is not cancelled, which is why
``ilc`` runs on ADRC and ``ilc_pd`` on the law alone.

The table is the controller's learned state (``learned_state = ("table",)``): kept from one
episode to the next (``keep="learned"``), saved in its state file, zero as built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.signal import butter, sosfiltfilt

from ..exceptions import ConfigError
from ..model.arm import Arm
from . import adrc, pd
from .adrc import eso_gains
from .base import Schedule, TrackingController
from .config import LawConfig
from .gains import Gains, gain
from .layout import Layout


def q_filter(x: np.ndarray, cutoff: float, dt: float) -> np.ndarray:
    """The zero-phase low-pass Q of ILC along the first axis of ``x`` (samples dt [s]
    apart): a second-order Butterworth of cut-off ``cutoff`` [Hz] run forward and backward
    (no phase; gain |H|^2, -6 dB at the cut-off). A cut-off at or beyond the Nyquist
    frequency 1 / (2 dt) passes x as it is."""
    nyquist = 0.5 / dt
    if cutoff >= nyquist:
        return np.array(x, dtype=float)
    sos = butter(2, cutoff / nyquist, output="sos")
    if x.shape[0] <= 3 * (2 * sos.shape[0] + 1):  # too short for sosfiltfilt's padding
        return np.array(x, dtype=float)
    return sosfiltfilt(sos, x, axis=0)


def _advanced(x: np.ndarray, shift: int) -> np.ndarray:
    """Row k of x is row k + shift of the input; the last rows repeat its last."""
    if shift <= 0:
        return x
    tail = np.repeat(x[-1:], min(shift, len(x)), axis=0)
    return np.concatenate((x[shift:], tail))[: len(x)]


def aligned_error(result, lead: int) -> tuple[np.ndarray, np.ndarray]:
    """(e, e'): the error the controller measured, aligned: the measured q_m and v_m (the
    true state when the run kept no measurement) advanced by the sensor's delay (its
    ``meta["sensor"]["delay"]`` ticks: q_m[k] reads q[k - delay]) plus ``lead`` ticks,
    less the reference at the tick itself, so that row k is q[k + lead] - q_ref[k] as the
    sensors read it; the last rows hold the last sample."""
    q_m, v_m = result.measured()
    if q_m.shape[1] != result.s_ref.shape[1]:
        raise ConfigError(
            "ilc", result.robot, "learns on arms of revolute and prismatic joints only"
        )
    sensor = result.meta.get("sensor") or {}
    shift = (int(sensor.get("delay", 0)) if result.q_m is not None else 0) + int(lead)
    q_home = result.q_ref - result.s_ref  # on an arm of R^n
    e = (_advanced(q_m, shift) - q_home) - result.s_ref
    return e, _advanced(v_m, shift) - result.v_ref


@dataclass(frozen=True)
class IlcPdGains(Gains):
    """The learning's gains: the Q-filter's cut-off, the learning gain and the lead."""

    cutoff: float = gain(
        30.0,
        unit="Hz",
        meaning="cut-off of the zero-phase Q-filter of the learned table",
        rule="30 Hz (measured best under realistic sensing on UR5)",
        check="positive",
        search=(3.0, 100.0),
        log=True,
        stable=(0.0, 1000.0),
        stable_note="below the Nyquist frequency 1 / (2 dt) (1 kHz at dt = 0.5 ms), and "
        "within what the inner loop tracks with little phase lag: beyond that the "
        "learned error grows from episode to episode",
    )
    learning_gain: float = gain(
        1.0,
        unit="-",
        meaning="learning gain gamma: the share of an episode's error the table takes",
        rule="1",
        check="positive",
        search=(0.1, 1.5),
        stable=(0.0, 2.0),
        stable_note="P-type ILC contracts for |1 - gamma G| < 1 below the cut-off "
        "(G ~ 1 for an inner loop that tracks: 0 < gamma < 2)",
    )
    lead: int = gain(
        0,
        unit="ticks",
        meaning="ticks by which the learned error is advanced beyond the sensor's delay",
        rule="0 (the sensor's delay is aligned for already)",
        check="index",
        integer=True,
    )  # not searched: a tuning of a few trials found every lead >= 1 worse, most ruinous


@dataclass(frozen=True)
class IlcGains(IlcPdGains):
    """ILC through the reference on linear ADRC: the ESO's bandwidth and the learning's."""

    eso_bandwidth: float = gain(
        400.0,
        unit="1/s",
        meaning="ESO bandwidth w of the inner ADRC loop: its error poles at -w",
        rule="min(10 (k1 + k2), 0.2 / dt), as adrc's",
        check="positive",
        search=(50.0, 1500.0),
        log=True,
        stable=(0.0, 2000.0),
        stable_note="explicit Euler of the ESO: w dt well under 1",
    )

    @classmethod
    def for_arm(cls, arm, law: LawConfig) -> IlcGains:
        """The ESO as adrc's rule sets it, the learning's defaults."""
        return cls(eso_bandwidth=min(10.0 * law.bandwidth, 0.2 / law.dt))


def task_ticks(duration: float, dt: float) -> int:
    """The ticks of a task of ``duration`` [s] at ``dt`` [s] (as a run counts them)."""
    return max(1, int(round(duration / dt)))


class _Learning:
    """What both ILC controllers share: the table, its schedule and its update."""

    learned_state = ("table",)
    episodic = True

    @property
    def table(self) -> np.ndarray:
        """The learned table, one row per tick of the task (a view into X)."""
        return self.own_state("table")

    def _rows(self, first: int, n: int) -> np.ndarray:
        table = self.table
        if first < 0 or first + n > table.shape[0]:
            raise ConfigError(
                f"{self.name} table",
                f"ticks {first}..{first + n - 1}",
                f"are beyond its {table.shape[0]} rows (the task it was built for: "
                "build it for the run's duration)",
            )
        return table[first : first + n]

    def learn_episode(self, result) -> None:
        """The table of the next episode from this episode's measured error (see the
        module's docstring); a diverged episode teaches nothing, and a result that does
        not hold every tick of the task is refused (ConfigError)."""
        table = self.table
        if result.diverged:
            return
        if result.n != table.shape[0]:
            raise ConfigError(
                f"{self.name} episode",
                f"{result.n} samples",
                f"must hold every one of the task's {table.shape[0]} ticks (record_every = 1)",
            )
        g = self.gains
        e, e_dot = aligned_error(result, g.lead)
        step = self._update(result, e, e_dot)
        table[...] = q_filter(table + g.learning_gain * step, g.cutoff, self.dt)


class IlcController(_Learning, TrackingController):
    """ILC through the reference (``ilc``) on linear ADRC: ADRC's kernel tracks the
    reference plus the learned correction ds (and its derivatives)."""

    name = "ilc"
    kernel = staticmethod(adrc.step)
    gains_class = IlcGains

    def __init__(self, arm: Arm, law: LawConfig, duration: float, gains: IlcGains | None = None):
        gains = IlcGains() if gains is None else gains
        n = task_ticks(duration, law.dt)
        params = Layout((("l", 3),))  # adrc's fields first, in its order
        state = Layout((("z_hat", (3, arm.nv)), ("started", 1), ("table", (n, arm.nv))))
        values = {"l": np.array(eso_gains(gains.eso_bandwidth))}
        super().__init__(arm, law, gains, params, state, values)

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Clear the ESO and the table (a fresh start; ``restart`` keeps the table)."""
        super().reset(t, q, v)
        self.X[self._own_state_at : -self.nv - 1] = 0.0

    def schedule(self, first: int, n: int) -> Schedule:
        """The correction (ds, ds', ds'') of ticks first..first + n - 1."""
        ds = self._rows(first, n)
        ds_dot = np.gradient(ds, self.dt, axis=0) if n > 1 else np.zeros_like(ds)
        ds_ddot = np.gradient(ds_dot, self.dt, axis=0) if n > 1 else np.zeros_like(ds)
        return Schedule(correction=(ds.copy(), ds_dot, ds_ddot))

    def _update(self, result, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        return -e  # P-type: move the reference against the error


class IlcPdController(_Learning, TrackingController):
    """Torque ILC (``ilc_pd``) on the law alone: a feed-forward torque table."""

    name = "ilc_pd"
    kernel = staticmethod(pd.step)
    gains_class = IlcPdGains

    def __init__(self, arm: Arm, law: LawConfig, duration: float, gains: IlcPdGains | None = None):
        gains = IlcPdGains() if gains is None else gains
        n = task_ticks(duration, law.dt)
        state = Layout((("table", (n, arm.nv)),))
        super().__init__(arm, law, gains, Layout(()), state, {})

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Clear the table (a fresh start; ``restart`` keeps it)."""
        super().reset(t, q, v)
        self.table[...] = 0.0

    def schedule(self, first: int, n: int) -> Schedule:
        """The feed-forward torques of ticks first..first + n - 1."""
        return Schedule(feedforward=self._rows(first, n).copy())

    def _update(self, result, e: np.ndarray, e_dot: np.ndarray) -> np.ndarray:
        """The law's PD feedback torque on the error, at the reference's nominal M."""
        k1, k2 = self.law.k1, self.law.k2
        acc = k1 * k2 * e + (k1 + k2) * e_dot  # [rad/s^2]
        out = np.empty_like(acc)
        model, data = self.model, self.model.createData()
        for k, q_ref in enumerate(result.q_ref):
            M = pin.crba(model, data, q_ref)
            out[k] = -(np.triu(M) + np.triu(M, 1).T) @ acc[k]
        return out
