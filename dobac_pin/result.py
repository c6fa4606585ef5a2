"""The typed record of one closed-loop run, saved to and loaded from ``.npz`` losslessly."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .exceptions import DobacError
from .io import write_atomic

ARRAYS = (
    "t", "q", "v", "tau", "q_ref", "s_ref", "v_ref", "a_ref", "e",
    "lumped_true", "lumped_hat", "f_hat", "xi_hat", "value", "wa_norm", "wc_norm", "saturated",
)  # fmt: skip


@dataclass
class SimulationResult:
    """One run, sampled at the control ticks t[k] = k dt.

    ``q``, ``v`` are measured at t[k]; ``tau`` is the torque held over [t[k], t[k+1]);
    ``e`` = q - q_ref in tangent coordinates (z1); ``lumped_true`` = v' - M^-1 tau at t[k]
    (the ground truth of f + d, with M the controller's nominal model); ``lumped_hat`` =
    the controller's estimate (f_hat + xi_hat; f_hat alone for Controller 2).
    """

    t: np.ndarray  # (n,) [s]
    q: np.ndarray  # (n, nq)
    v: np.ndarray  # (n, nv) [rad/s]
    tau: np.ndarray  # (n, nv) [N m]
    q_ref: np.ndarray  # (n, nq) reference configuration
    s_ref: np.ndarray  # (n, nv) the same as a tangent vector about the home configuration
    v_ref: np.ndarray  # (n, nv)
    a_ref: np.ndarray  # (n, nv)
    e: np.ndarray  # (n, nv) [rad]
    lumped_true: np.ndarray  # (n, nv) [rad/s^2]
    lumped_hat: np.ndarray  # (n, nv)
    f_hat: np.ndarray  # (n, nv)
    xi_hat: np.ndarray  # (n, nv)
    value: np.ndarray  # (n,) critic value V_hat
    wa_norm: np.ndarray  # (n,) Frobenius norm of the actor weights
    wc_norm: np.ndarray  # (n,) norm of the critic weights
    saturated: np.ndarray  # (n,) bool: the torque was clipped at this tick
    controller: str = ""
    robot: str = ""
    dt: float = 0.0
    joint_names: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.t)

    @property
    def nv(self) -> int:
        return self.v.shape[1]

    @property
    def duration(self) -> float:
        return float(self.t[-1] + self.dt) if self.n else 0.0

    def truncated(self, n: int) -> SimulationResult:
        """The first n ticks (the trajectory up to a divergence, say)."""
        kw = {name: getattr(self, name)[:n] for name in ARRAYS}
        rest = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ARRAYS}
        return SimulationResult(**kw, **rest)

    def save(self, path: str | Path) -> Path:
        """Write every array and the metadata to ``path`` (.npz), atomically."""
        header = {
            "controller": self.controller, "robot": self.robot, "dt": self.dt,
            "joint_names": list(self.joint_names), "meta": self.meta, "format": 1,
        }  # fmt: skip
        arrays = {name: getattr(self, name) for name in ARRAYS}
        return write_atomic(path, lambda f: np.savez(f, header=json.dumps(header), **arrays))

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        path = Path(path)
        if not path.is_file():
            raise DobacError(f"no result file at {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                header = json.loads(str(z["header"]))
                arrays = {name: z[name] for name in ARRAYS}
        except (OSError, ValueError, KeyError) as exc:
            raise DobacError(f"{path} is not a dobac_pin result file: {exc}") from exc
        return cls(
            **arrays, controller=header["controller"], robot=header["robot"],
            dt=float(header["dt"]), joint_names=tuple(header["joint_names"]), meta=header["meta"],
        )  # fmt: skip
