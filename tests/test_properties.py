"""Property-based tests (hypothesis) of dobac_pin.

1. Random serial chains written as URDF strings (1-7 joints, revolute / prismatic /
   continuous, aligned or unaligned axes, random masses, inertias, limits and efforts):
   each loads, gets default settings, runs Controller 1 (DOBAC) for 1 s without
   diverging, and its plant's physics agrees with Pinocchio at a random state (ABA and
   RNEA invert each other, M is symmetric positive definite and the inverse of
   computeMinverse, the nominal arm's minverse is the inverse of its mass matrix).
2. Random configurations (LawConfig, DobacGains with its RbfConfigs; PlantConfig, its Friction,
   SinusoidalDisturbance and Payloads) drawn from valid and invalid values: a config is
   either accepted and a 0.05 s run on two_link_planar gives finite output, or it is
   rejected with dobac_pin.ConfigError; finite but absurd values (1e300) may also end in
   DivergenceError, a payload on an unknown frame in FrameNotFound. No other exception
   may escape.

Every property counts the examples it ran (EXAMPLES); the count goes into the test's
``record_property`` (the JUnit XML), its printed summary (``-s``) and the message of an
assertion on the minimum count. ``test_zz_summary`` prints them all, with how many
configurations ran, were rejected or diverged. DOBAC_PROPERTY_SCALE multiplies the
number of examples (default 1: about 20 s on two cores).
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections import Counter
from decimal import Decimal
from fractions import Fraction

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st

import dobac_pin as dp
from dobac_pin import ConfigError, DivergenceError, FrameNotFound
from dobac_pin.control import make_controller
from dobac_pin.model import load_arm
from dobac_pin.studies import TorqueLimitWarning, defaults_for

EXAMPLES: Counter = Counter()  # examples each property ran (shrinking replays included)

# DOBAC_PROPERTY_SCALE=10 runs ten times the examples (a nightly or a local deep run).
SCALE = float(os.environ.get("DOBAC_PROPERTY_SCALE", "1"))
CHAIN_EXAMPLES = max(1, round(40 * SCALE))
CONFIG_EXAMPLES = max(1, round(300 * SCALE))
CHAIN_DURATION = 1.0  # [s]
CONFIG_DURATION = 0.05  # [s]

COMMON = dict(
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=True,
)


def report_examples(record_property, key: str, minimum: int) -> None:
    n = EXAMPLES[key]
    record_property("hypothesis_examples", n)
    print(f"\n[hypothesis] {key}: {n} examples")
    assert n >= minimum, f"{key} ran only {n} hypothesis examples (expected >= {minimum})"


def non_finite(result: dp.SimulationResult, names=None) -> list[str]:
    """Names of the result's float arrays that hold a non-finite entry."""
    from dobac_pin.sim.result import ARRAYS

    bad = []
    for name in names or ARRAYS:
        x = np.asarray(getattr(result, name))
        if x.dtype.kind == "f" and not np.all(np.isfinite(x)):
            bad.append(name)
    return bad


def symmetric_from_upper(U: np.ndarray) -> np.ndarray:
    """The full matrix from the upper triangle Pinocchio fills (independent of dobac_pin)."""
    U = np.triu(U)
    return U + np.triu(U, 1).T


# =========================================================================================
# 1. Random serial chains as URDF strings
# =========================================================================================

JOINT_TYPES = ("revolute", "prismatic", "continuous")
CARTESIAN = [tuple(float(s) * e for e in row) for row in np.eye(3) for s in (1, -1)]


def fmt(x: float) -> str:
    return repr(float(x))


def unit_vector():
    """A random direction: a signed Cartesian axis or a normalised random vector."""
    raw = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 3).filter(
        lambda v: math.sqrt(sum(c * c for c in v)) > 0.2
    )
    normalised = raw.map(lambda v: tuple(c / math.sqrt(sum(d * d for d in v)) for c in v))
    return st.one_of(st.sampled_from(CARTESIAN), normalised)


@st.composite
def inertia_tensor(draw):
    """(ixx, iyy, izz, ixy, ixz, iyz): diagonally dominant, hence positive definite."""
    d = [draw(st.floats(1e-3, 0.1)) for _ in range(3)]
    bound = 0.45 * min(d)  # each row's two off-diagonals sum to < 0.9 of the smallest diagonal
    off = [draw(st.floats(-bound, bound)) for _ in range(3)]
    return (*d, *off)


@st.composite
def joint_spec(draw):
    kind = draw(st.sampled_from(JOINT_TYPES))
    spec = {
        "type": kind,
        "axis": draw(unit_vector()),
        "length": draw(st.floats(0.05, 0.5)),  # distance to the previous joint [m]
        "direction": draw(unit_vector()),
        "rpy": tuple(draw(st.floats(-math.pi, math.pi)) for _ in range(3)),
        "mass": draw(st.floats(0.1, 5.0)),
        "com": tuple(draw(st.floats(-0.25, 0.25)) for _ in range(3)),
        "inertia": draw(inertia_tensor()),
        # log-uniform in [1, 1000] N m (or N)
        "effort": 10 ** draw(st.floats(0.0, 3.0)),
        "velocity": draw(st.floats(1.0, 20.0)),
    }
    if kind == "revolute":
        spec["limits"] = (draw(st.floats(-3.0, -0.3)), draw(st.floats(0.3, 3.0)))
    elif kind == "prismatic":
        spec["limits"] = (draw(st.floats(-0.5, -0.05)), draw(st.floats(0.05, 0.5)))
    return spec


def chain_urdf(joints: list[dict], name: str = "random_chain") -> str:
    links = ['<link name="base_link"/>']
    parts = []
    for i, j in enumerate(joints):
        ixx, iyy, izz, ixy, ixz, iyz = j["inertia"]
        links.append(
            f'<link name="link{i}"><inertial>'
            f'<origin xyz="{" ".join(map(fmt, j["com"]))}" rpy="0 0 0"/>'
            f'<mass value="{fmt(j["mass"])}"/>'
            f'<inertia ixx="{fmt(ixx)}" iyy="{fmt(iyy)}" izz="{fmt(izz)}" ixy="{fmt(ixy)}" '
            f'ixz="{fmt(ixz)}" iyz="{fmt(iyz)}"/></inertial></link>'
        )
        parent = "base_link" if i == 0 else f"link{i - 1}"
        xyz = [j["length"] * c for c in j["direction"]] if i > 0 else [0.0, 0.0, 0.0]
        if "limits" in j:
            lo, hi = j["limits"]
            limit = (
                f'<limit lower="{fmt(lo)}" upper="{fmt(hi)}" effort="{fmt(j["effort"])}" '
                f'velocity="{fmt(j["velocity"])}"/>'
            )
        else:
            limit = f'<limit effort="{fmt(j["effort"])}" velocity="{fmt(j["velocity"])}"/>'
        parts.append(
            f'<joint name="joint{i}" type="{j["type"]}">'
            f'<parent link="{parent}"/><child link="link{i}"/>'
            f'<origin xyz="{" ".join(map(fmt, xyz))}" rpy="{" ".join(map(fmt, j["rpy"]))}"/>'
            f'<axis xyz="{" ".join(map(fmt, j["axis"]))}"/>{limit}</joint>'
        )
    # A tool frame at the tip (a massless fixed link, as URDFs usually have).
    last = f"link{len(joints) - 1}"
    links.append('<link name="tool"/>')
    parts.append(
        f'<joint name="tool_joint" type="fixed"><parent link="{last}"/><child link="tool"/>'
        '<origin xyz="0.1 0 0"/></joint>'
    )
    return f'<?xml version="1.0"?><robot name="{name}">{"".join(links)}{"".join(parts)}</robot>'


@st.composite
def chain_and_state(draw):
    joints = draw(st.lists(joint_spec(), min_size=1, max_size=7))
    # A random state: tangent coordinates about home inside the limits (any angle for a
    # continuous joint), velocities, torques and a time.
    s = []
    for j in joints:
        lo, hi = j.get("limits", (-math.pi, math.pi))
        s.append(draw(st.floats(lo, hi)))
    nv = len(joints)
    v = draw(st.lists(st.floats(-3.0, 3.0), min_size=nv, max_size=nv))
    tau = draw(st.lists(st.floats(-50.0, 50.0), min_size=nv, max_size=nv))
    t = draw(st.floats(0.0, 20.0))
    return joints, np.array(s), np.array(v), np.array(tau), t


def physics_checks(arm: dp.Arm, plant: dp.Plant, t, s, v, tau) -> None:
    q = pin.integrate(plant.model, pin.neutral(plant.model), s)
    nv = plant.nv
    # Forward then inverse dynamics (friction and disturbance included) give tau back.
    a = plant.acceleration(t, q, v, tau)
    assert np.all(np.isfinite(a))
    tau_back = plant.inverse_dynamics(t, q, v, a)
    bias = pin.rnea(plant.model, plant.data, q, v, np.zeros(nv)) + plant.external(t, v)
    scale = max(1.0, np.abs(tau).max(), np.abs(bias).max())
    err = np.abs(tau_back - tau).max()
    note(f"ID(FD(tau)) error {err:.3g} (scale {scale:.3g})")
    assert err <= 1e-8 * scale, f"RNEA(ABA(tau)) - tau = {err:.3g}, relative {err / scale:.3g}"

    # The plant's mass matrix: symmetric positive definite, the inverse of computeMinverse.
    M = plant.mass_matrix(q)
    assert M.shape == (nv, nv)
    np.testing.assert_array_equal(M, M.T)
    eig = np.linalg.eigvalsh(M)
    assert eig.min() > 0, f"M(q) is not positive definite: eigenvalues {eig}"
    cond = eig.max() / eig.min()
    note(f"cond(M) = {cond:.3g}")
    Minv = symmetric_from_upper(pin.computeMinverse(plant.model, plant.data, q))
    np.testing.assert_allclose(
        np.linalg.inv(Minv),
        M,
        rtol=0,
        atol=1e-8 * np.abs(M).max(),
        err_msg="plant.mass_matrix(q) != inv(pin.computeMinverse)",
    )
    # The same against pin.crba's own upper triangle (mass_matrix mirrors it, nothing else).
    np.testing.assert_array_equal(np.triu(M), np.triu(pin.crba(plant.model, plant.data, q)))

    # The nominal model: minverse(q) is the inverse of mass_matrix(q).
    Ma, Mi = arm.mass_matrix(q), arm.minverse(q)
    np.testing.assert_array_equal(Mi, Mi.T)
    np.testing.assert_allclose(
        Mi @ Ma,
        np.eye(nv),
        rtol=0,
        atol=1e-8 * max(1.0, cond / 1e4),
        err_msg="arm.minverse(q) @ arm.mass_matrix(q) != I",
    )
    # No payload in the defaults: the nominal and the true mass matrices coincide.
    np.testing.assert_allclose(Ma, M, rtol=1e-12, atol=1e-12 * np.abs(M).max())


@settings(max_examples=CHAIN_EXAMPLES, **COMMON)
@given(chain_and_state())
def random_chain_property(case):
    EXAMPLES["random_chains"] += 1
    joints, s, v, tau, t = case
    xml = chain_urdf(joints)
    note(xml)
    arm = load_arm(xml)
    n = len(joints)
    n_continuous = sum(j["type"] == "continuous" for j in joints)
    assert arm.nv == n and arm.nq == n + n_continuous
    assert arm.joint_names == [f"joint{i}" for i in range(n)]
    assert arm.tool_frame == "tool"
    assert np.all(arm.prismatic_mask() == [j["type"] == "prismatic" for j in joints])

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TorqueLimitWarning)  # a weak motor: limits off
        run = defaults_for(arm)
    plant = dp.Plant(arm, run.plant)
    physics_checks(arm, plant, t, s, v, tau)

    reference = run.build_reference(arm)
    ctl = make_controller("dobac", arm, run.law, reference, CHAIN_DURATION, gains=run.gains)
    try:
        result = dp.simulate(plant, ctl, reference, CHAIN_DURATION, max_velocity=run.max_velocity)
    except DivergenceError as exc:  # pragma: no cover - the failure being looked for
        raise AssertionError(f"DOBAC diverged on a random chain: {exc}") from exc
    assert result.n == round(CHAIN_DURATION / run.law.dt)
    bad = non_finite(result)
    assert not bad, f"non-finite entries in {bad}"


def test_random_chains(record_property):
    random_chain_property()
    report_examples(record_property, "random_chains", min(CHAIN_EXAMPLES, 10))


# =========================================================================================
# 2. Random configurations: accepted (and a short run is finite) or ConfigError
# =========================================================================================
#
# Every field value is drawn from one of several pools, whose tag says what the package
# must do with it:
#   ok       valid: the run must succeed with finite output
#   extreme  finite but absurd (1e300): accepted or rejected, a run may diverge, but only
#            with ConfigError or DivergenceError, and a result has finite q, v and tau
#   either   debatable (a 0-d array, a NumPy integer substep count, an unusable seed of
#            an RBF layout that may not use it): ConfigError or success
#   len      a per-joint tuple of the wrong length for the 2-DOF arm: ConfigError (at
#            construction or when the controller or plant is built)
#   frame    a payload on a frame the arm lacks: FrameNotFound (or ConfigError)
#   bad      invalid (negative, zero, nan, inf, a string, None, a bool...): ConfigError
#
# Each example is drawn in one of three modes: "valid" (every field from its ok pool),
# "one" (one field, the target, from its other pools, the rest ok) and "mixed" (every
# field from any pool), so that valid configurations, single faults and combinations are
# all well represented.

NAN, INF = float("nan"), float("inf")
MODES = ("valid", "one", "one", "mixed")


def numeric_types(strategy):
    """The same number as float, NumPy scalar or Fraction (all numbers.Real), or int."""
    return strategy.flatmap(
        lambda x: st.sampled_from(
            [float(x), np.float64(x), np.float32(x), Fraction(x).limit_denominator(10**6)]
            + ([int(x)] if float(x).is_integer() else [])
        )
    )


NOT_A_NUMBER = st.sampled_from(
    [
        "30",
        "",
        None,
        True,
        False,
        np.bool_(True),
        [1.0],
        (1.0,),
        {"x": 1.0},
        1j,
        Decimal("1"),
        10**400,
        object(),
    ]
)


EXTREME = (1e12, 1e300, 1e-300)


def scalar(lo: float, hi: float, zero_ok: bool = False, extreme=EXTREME) -> dict:
    """Pools of a scalar gain (k1, dt, ...): valid in [lo, hi] (or 0 if zero_ok)."""
    ok = numeric_types(st.floats(lo, hi) | st.sampled_from([lo, hi]))
    bad = st.one_of(
        st.sampled_from([NAN, INF, -INF, -1.0, -1e-9, -1e300]),
        st.floats(max_value=-1e-12, allow_nan=False, allow_infinity=False),
        NOT_A_NUMBER,
    )
    if zero_ok:
        ok = ok | st.sampled_from([0, 0.0])
    else:
        bad = bad | st.sampled_from([0, 0.0, -0.0])
    return {
        "ok": ok,
        "extreme": st.sampled_from(extreme),
        "either": st.just(np.array(lo)),  # a 0-d array
        "bad": bad,
    }


def vector(lo: float, hi: float, allow_zero: bool, nv: int = 2) -> dict:
    """Pools of a per-joint vector (Q, R, K_V, friction, disturbance): 1 or nv entries."""
    entry = st.floats(lo, hi).filter(lambda x: allow_zero or x != 0.0)
    entries = st.lists(entry, min_size=1, max_size=1) | st.lists(entry, min_size=nv, max_size=nv)
    bad_entry = st.sampled_from([NAN, INF, -INF, "1", None, True, 10**400, [1.0]])
    if lo >= 0:
        bad_entry = bad_entry | st.sampled_from([-1.0, -1e-6])
        if not allow_zero:
            bad_entry = bad_entry | st.just(0.0)

    @st.composite
    def with_bad_entry(draw):
        xs = draw(entries)
        xs[draw(st.integers(0, len(xs) - 1))] = draw(bad_entry)
        return tuple(xs)

    return {
        "ok": st.one_of(entries.map(tuple), entries.map(list), entries.map(np.array), entry),
        "len": st.lists(entry, min_size=nv + 1, max_size=7).map(tuple),
        "extreme": st.sampled_from([(1e300,), (1e300,) * nv, (-1e300,)]).filter(
            lambda v: lo < 0 or v[0] > 0
        ),
        "bad": with_bad_entry() | st.sampled_from([(), [], None, "abc", "", 1j, np.ones((2, 2))]),
    }


class Picker:
    """Draws field values by mode (see above) and collects their tags."""

    def __init__(self, draw, names: list[str]):
        self.draw = draw
        self.mode = draw(st.sampled_from(MODES))
        self.target = draw(st.sampled_from(names)) if self.mode == "one" else None
        self.tags: set[str] = set()
        note(f"mode {self.mode}, target {self.target}")

    def targeted(self, name: str) -> bool:
        return self.target is not None and (
            self.target == name or self.target.startswith(name + ".")
        )

    def include(self, name: str) -> bool:
        """Whether to set an optional field (always the target and its parents)."""
        return self.targeted(name) or self.draw(st.booleans())

    def value(self, name: str, pools: dict):
        if self.mode == "mixed":
            tags = list(pools)
        elif self.mode == "one" and self.target == name:
            tags = [t for t in pools if t != "ok"]
        else:
            tags = ["ok"]
        tag = self.draw(st.sampled_from(tags))
        self.tags.add(tag)
        return self.draw(pools[tag])

    def fields(self, prefix: str, spec: dict) -> dict:
        return {
            k: self.value(prefix + k, pools)
            for k, pools in spec.items()
            if self.include(prefix + k)
        }


def target_names(spec: dict, prefix: str = "") -> list[str]:
    return [prefix + k for k, pools in spec.items() if set(pools) - {"ok"}]


RBF_FIELDS = {
    "n_nodes": {
        "ok": st.integers(1, 30) | st.integers(1, 30).map(np.int64),
        "bad": st.sampled_from([0, -1, 2.5, 10.0, "10", None, True, np.bool_(True)]),
    },
    "width": scalar(0.1, 5.0),
    "layout": {
        "ok": st.sampled_from(["diagonal", "random"]),
        "bad": st.sampled_from(["grid", "", None, 3, "RANDOM", ["random"]]),
    },
    # The seed only matters for the random layout; a wrong one must still not crash.
    "seed": {"ok": st.integers(0, 2**32 - 1), "either": st.sampled_from([-1, 1.5, "x", [1, -2]])},
}
WRONG_RBF = st.sampled_from([None, "random", {"n_nodes": 10}, 10, (10, 1.0)])

DOBAC_FIELDS = {
    "k1": scalar(0.5, 100.0),
    "k2": scalar(0.5, 100.0),
    "observer_bandwidth": scalar(0.5, 200.0),
    "beta": scalar(0.5, 500.0),
    "kc1": scalar(0.0, 20.0, zero_ok=True),
    "kc2": scalar(0.0, 5.0, zero_ok=True),
    "ka1": scalar(0.0, 50.0, zero_ok=True),
    "ka2": scalar(0.0, 5.0, zero_ok=True),
    "ka3": scalar(0.0, 20.0, zero_ok=True),
    "gamma": scalar(0.01, 5.0),
    "dt": scalar(1e-4, 2e-3, extreme=(1e12, 1e300)),  # a tiny dt: 10^298 ticks
    "critic_scale": scalar(0.01, 1.0),
    "actor_margin": scalar(0.0, 1.0, zero_ok=True),
    "min_angle_scale": scalar(0.01, 2.0),
    "min_rate_scale": scalar(0.05, 5.0),
    "Q": vector(0.0, 1000.0, allow_zero=True),
    "R": vector(0.0, 10.0, allow_zero=False),
    "K_V": vector(-0.01, 0.01, allow_zero=True),
    "torque_limits": {"ok": st.booleans()},
}
LAW_FIELDS = ("k1", "k2", "dt", "torque_limits")
DOBAC_TARGETS = (
    target_names(DOBAC_FIELDS)
    + [f"{rbf}.{k}" for rbf in ("actor_rbf", "critic_rbf") for k in target_names(RBF_FIELDS)]
    + ["actor_rbf", "critic_rbf"]  # the wrong type
)


def _critic_step_unstable(kwargs: dict, critic_rbf: dict) -> bool:
    """Whether the critic's learning step (Eq. 16, explicit Euler over dt) is beyond
    Euler's stability bound for valid values: its rate kc1 |K|^2 reaches kc1 gamma^2 N
    (at z1' = 0, every basis function near 1), and the step diverges once that times dt
    passes 2. Such a configuration is valid, and may diverge."""
    d, law = dp.DobacGains(), dp.LawConfig()
    try:
        kc1 = float(kwargs.get("kc1", d.kc1))
        gamma = float(kwargs.get("gamma", d.gamma))
        dt = float(kwargs.get("dt", law.dt))
        n_c = int(critic_rbf.get("n_nodes", d.critic_rbf.n_nodes))
    except (TypeError, ValueError, OverflowError):
        return False  # a bad value: the config is refused anyway
    try:
        return kc1 * gamma * gamma * n_c * dt >= 1.0
    except OverflowError:
        return True


@st.composite
def dobac_config(draw):
    """A thunk building a LawConfig and DobacGains from drawn fields, and the tags of the
    fields."""
    pick = Picker(draw, DOBAC_TARGETS)
    kwargs = pick.fields("", DOBAC_FIELDS)
    rbfs = {}
    for name in ("actor_rbf", "critic_rbf"):
        if pick.target == name or (pick.mode == "mixed" and draw(st.integers(0, 4)) == 0):
            kwargs[name] = draw(WRONG_RBF)
            pick.tags.add("bad")
        elif pick.include(name):
            rbfs[name] = pick.fields(name + ".", RBF_FIELDS)
    note(f"LawConfig / DobacGains({kwargs!r}, RBFs {rbfs!r})")
    if _critic_step_unstable(kwargs, rbfs.get("critic_rbf", {})):
        pick.tags.add("extreme")

    def build():
        law = {k: kwargs[k] for k in LAW_FIELDS if k in kwargs}
        gains = {k: v for k, v in kwargs.items() if k not in LAW_FIELDS}
        rbf = {k: dp.RbfConfig(**v) for k, v in rbfs.items()}
        return dp.LawConfig(**law), dp.DobacGains(**gains, **rbf)

    return build, pick.tags


ARM = dp.load_builtin("two_link_planar")
RUN = dp.paper_simulation()  # the paper's Sec. 4.1 study
REFERENCE = RUN.build_reference(ARM)
CONTROLLERS = st.sampled_from(["dobac", "dobac", "ac", "pd", "oracle"])


def closed_loop(controller_cfg, plant_cfg, controller: str):
    """The closed loop of ``controller`` under ``controller_cfg`` = (law, DOBAC's gains)."""
    law, gains = controller_cfg
    plant = dp.Plant(ARM, plant_cfg)
    dobac = {"controller1": gains, "controller2": gains}
    ctl = make_controller(
        controller, ARM, law, REFERENCE, CONFIG_DURATION, plant=plant, gains=dobac
    )
    return dp.simulate(plant, ctl, REFERENCE, CONFIG_DURATION)


def check_outcome(build, tags: set[str]) -> None:
    """Run ``build`` (the configs, then the closed loop) and check that its outcome is one
    the tags allow."""
    note(f"tags: {sorted(tags)}")
    must_reject = bool(tags & {"bad", "len", "frame"})
    rejections = (ConfigError, FrameNotFound) if "frame" in tags else (ConfigError,)
    may_diverge = "extreme" in tags
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # overflow in absurd cases
            result = build()
    except rejections as exc:
        note(f"rejected: {exc}")
        OUTCOMES["rejected"] += 1
        if not (must_reject or may_diverge or "either" in tags):
            raise AssertionError(f"a valid configuration was rejected: {exc}") from exc
        return
    except DivergenceError as exc:
        OUTCOMES["diverged"] += 1
        if not (may_diverge and not must_reject):
            raise AssertionError(f"unexpected divergence: {exc}") from exc
        return
    OUTCOMES["ran"] += 1
    if must_reject:
        raise AssertionError(f"an invalid configuration was accepted (tags {sorted(tags)})")
    bad = non_finite(result, ("q", "v", "tau") if may_diverge else None)
    assert not bad, f"an accepted configuration gave non-finite {bad} without DivergenceError"
    assert result.n == round(CONFIG_DURATION / result.dt)


OUTCOMES: Counter = Counter()  # rejected / diverged / ran, over both config properties


@settings(max_examples=CONFIG_EXAMPLES, **COMMON)
@given(dobac_config(), CONTROLLERS, st.booleans())
def dobac_config_property(drawn, controller, plant_limits):
    EXAMPLES["dobac_config"] += 1
    build, tags = drawn
    if controller in ("pd", "oracle") and "len" in tags:
        # These ignore Q, R, K_V and the RBFs: a wrong-length tuple there is harmless.
        tags = (tags - {"len"}) | {"either"}
    # With the plant's saturation off too, nothing bounds the torque an absurd gain asks.
    plant_cfg = dataclasses.replace(RUN.plant, torque_limits=plant_limits)
    check_outcome(lambda: closed_loop(build(), plant_cfg, controller), tags)


def test_dobac_config(record_property):
    dobac_config_property()
    report_examples(record_property, "dobac_config", CONFIG_EXAMPLES // 2)


# --- PlantConfig, Friction, SinusoidalDisturbance, Payload ------------------------------

FRAMES = [f.name for f in ARM.model.frames]


def triples(n: int, lo: float, hi: float):
    xs = st.lists(st.floats(lo, hi), min_size=n, max_size=n)
    return st.one_of(xs.map(tuple), xs, xs.map(np.array))


@st.composite
def physical_inertia(draw):
    """(ixx, iyy, izz, ixy, ixz, iyz) of a rigid body (or 0): tr(S) 1 - S for a second-moment
    matrix S positive semi-definite (diagonally dominant), so that the principal moments
    satisfy A + B >= C."""
    if draw(st.booleans()):
        return (0.0,) * 6
    s = [draw(st.floats(0.0, 0.025)) for _ in range(3)]
    bound = 0.45 * min(s)
    sxy, sxz, syz = (draw(st.floats(-bound, bound)) for _ in range(3))
    return (s[1] + s[2], s[0] + s[2], s[0] + s[1], -sxy, -sxz, -syz)


FRICTION_FIELDS = {
    "viscous": vector(0.0, 10.0, allow_zero=True),
    "coulomb": vector(0.0, 2.0, allow_zero=True),
    "smoothing": scalar(1e-3, 1.0),
}
DISTURBANCE_FIELDS = {
    "amplitude": vector(-5.0, 5.0, allow_zero=True),
    "omega": vector(-10.0, 10.0, allow_zero=True),
    "phase": vector(-7.0, 7.0, allow_zero=True),
    "offset": vector(-5.0, 5.0, allow_zero=True),
}
PAYLOAD_REQUIRED = {
    "mass": {
        "ok": numeric_types(st.floats(0.0, 3.0)),
        "extreme": st.just(1e300),
        "bad": st.sampled_from([-1.0, NAN, INF, "1", None, True, 10**400]),
    },
    "frame": {
        "ok": st.sampled_from(FRAMES),
        "frame": st.sampled_from(["nope", "", "Link2"]),
        "bad": st.sampled_from([None, 3, b"link2", ("link2",)]),
    },
}
BAD_OFFSETS = [
    (0.0, 0.0),
    (0.0,) * 4,
    (NAN, 0.0, 0.0),
    (0.0, INF, 0.0),
    None,
    5,
    "abc",
    ("a", "b", "c"),
    (10**400, 0, 0),
]
BAD_INERTIAS = [
    (0.0,) * 5,
    (NAN,) + (0.0,) * 5,
    None,
    0.1,
    "abcdef",
    (-1.0, 0.1, 0.1, 0, 0, 0),  # a negative moment
    (0.1, 0.1, 0.1, 1.0, 0, 0),
]  # indefinite
PAYLOAD_OPTIONAL = {
    "offset": {"ok": triples(3, -0.5, 0.5), "bad": st.sampled_from(BAD_OFFSETS)},
    "inertia": {"ok": physical_inertia(), "bad": st.sampled_from(BAD_INERTIAS)},
}
PLANT_FIELDS = {
    "integrator": {
        "ok": st.sampled_from(["rk4", "euler"]),
        "bad": st.sampled_from(["rk45", "RK4", "", None, 4, ["rk4"]]),
    },
    "substeps": {
        "ok": st.integers(1, 4),
        "either": st.integers(1, 4).map(np.int64),
        "bad": st.sampled_from([0, -1, 1.5, 2.0, "2", None, True]),
    },
    "torque_limits": {"ok": st.booleans()},
}
WRONG_PART = {
    "friction": st.sampled_from([None, 5.3, "viscous", {"viscous": 1.0}]),
    "disturbance": st.sampled_from([3.0, "sine", {"amplitude": 1.0}]),
    "payloads": st.sampled_from([5, None, "payload", (1.0,), ({"mass": 1},)]),
}
PLANT_TARGETS = (
    target_names(PLANT_FIELDS)
    + target_names(FRICTION_FIELDS, "friction.")
    + target_names(DISTURBANCE_FIELDS, "disturbance.")
    + target_names({**PAYLOAD_REQUIRED, **PAYLOAD_OPTIONAL}, "payloads.")
    + list(WRONG_PART)
)


@st.composite
def plant_config(draw):
    """A thunk building a PlantConfig (and its parts) from drawn fields, and the tags."""
    pick = Picker(draw, PLANT_TARGETS)
    kwargs = pick.fields("", PLANT_FIELDS)
    parts = {}
    for name in WRONG_PART:
        if pick.target == name or (pick.mode == "mixed" and draw(st.integers(0, 4)) == 0):
            kwargs[name] = draw(WRONG_PART[name])
            pick.tags.add("bad")
        elif not pick.include(name):
            continue
        elif name == "friction":
            parts[name] = pick.fields("friction.", FRICTION_FIELDS)
        elif name == "disturbance":
            parts[name] = pick.fields("disturbance.", DISTURBANCE_FIELDS)
        else:
            n = draw(st.integers(1 if pick.targeted(name) else 0, 3))
            payloads = []
            for i in range(n):
                if i > 0 and pick.mode == "one":  # the fault, if any, is in the first one
                    saved, pick.target = pick.target, None
                payload = {
                    k: pick.value(f"payloads.{k}", pools) for k, pools in PAYLOAD_REQUIRED.items()
                }
                payload.update(pick.fields("payloads.", PAYLOAD_OPTIONAL))
                if i > 0 and pick.mode == "one":
                    pick.target = saved
                payloads.append(payload)
            parts[name] = (draw(st.sampled_from([tuple, list])), payloads)
    note(f"PlantConfig({kwargs!r}, parts {parts!r})")

    def build():
        built = dict(kwargs)
        if "friction" in parts:
            built["friction"] = dp.Friction(**parts["friction"])
        if "disturbance" in parts:
            built["disturbance"] = dp.SinusoidalDisturbance(**parts["disturbance"])
        if "payloads" in parts:
            container, payloads = parts["payloads"]
            built["payloads"] = container(dp.Payload(**p) for p in payloads)
        return dp.PlantConfig(**built)

    return build, pick.tags


@settings(max_examples=CONFIG_EXAMPLES, **COMMON)
@given(plant_config(), CONTROLLERS)
def plant_config_property(drawn, controller):
    EXAMPLES["plant_config"] += 1
    build, tags = drawn
    check_outcome(
        lambda: closed_loop((RUN.law, RUN.gains["controller1"]), build(), controller), tags
    )


def test_plant_config(record_property):
    plant_config_property()
    report_examples(record_property, "plant_config", CONFIG_EXAMPLES // 2)


def test_zz_summary(record_property):
    """The example counts of every property that ran in this session."""
    for key, n in sorted(EXAMPLES.items()):
        record_property(f"hypothesis_examples_{key}", n)
    counts = ", ".join(f"{k} = {n}" for k, n in sorted(EXAMPLES.items()))
    outcomes = ", ".join(f"{k} {n}" for k, n in sorted(OUTCOMES.items()))
    print(f"\n[hypothesis] examples per property: {counts}; config outcomes: {outcomes}")
    if not EXAMPLES:
        pytest.skip("no property ran in this session (run the whole file)")
