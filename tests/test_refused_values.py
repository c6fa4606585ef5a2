"""Values refused before they reach numpy or the run: CSV references
with samples too close, out of order or not starting at 0, CSV files larger than the
memory budget, huge URDF masses and inertias, huge payloads, frictions and disturbances,
controller aliases given twice, and the size refusal's advice on record_every.

Each is refused with a specific exception in Python and one line (exit status 2) on the
command line, before anything runs or is written.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from chains import chain_urdf
from test_cli import assert_one_line_error, run_cli

import dobac_pin as dp
from dobac_pin._validation import MEMORY_ENV, SizeLimitError
from dobac_pin.cli import main
from dobac_pin.exceptions import ConfigError, ModelError
from dobac_pin.model import load_arm
from dobac_pin.model.validate import MAX_INERTIA, MAX_LENGTH, MAX_MASS
from dobac_pin.plant.config import (
    MAX_TORQUE,
    MAX_VISCOUS,
    Friction,
    Payload,
    SinusoidalDisturbance,
)
from dobac_pin.reference.sampled import MAX_POSITION, MIN_SPACING, SampledReference
from dobac_pin.studies.sweep import point_spec

HUGE = (1e300, float("inf"), float("nan"))
SIMULATE = [
    "simulate",
    "--robot",
    "two_link_planar",
    "--controllers",
    "pd",
    "--duration",
    "0.01",
    "--quiet",
]


def csv(tmp_path, text: str, name: str = "ref.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


# --- CSV references --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, fragments",
    [
        (
            "0, 0, 0\n1e-300, 1, 1\n2, 0, 0\n",
            ("1e-06 s apart", "t = 0 s, 1e-300 s", "divide by the spacing"),
        ),
        ("0, 0, 0\n5e-7, 1, 1\n2, 0, 0\n", ("1e-06 s apart", "samples 1 and 2")),
        ("0, 0, 0\n1, 1, 1\n1, 0, 0\n", ("increase strictly", "samples 2 and 3")),
        ("0, 0, 0\n2, 1, 1\n1, 0, 0\n", ("increase strictly", "samples 2 and 3")),
        ("0, 0, 0\ninf, 1, 1\n", ("must be finite",)),
        ("0, 0, 0\n1, 1e300, 1\n", ("1e+300", f"+-{MAX_POSITION:g}")),
        ("1, 0, 0\n2, 1, 1\n", ("starts at t = 1 s", "subtract 1 s")),
        ("-0.5, 0, 0\n2, 1, 1\n", ("starts at t = -0.5 s",)),
    ],
)
def test_bad_csv_times_are_refused_naming_the_file(tmp_path, text, fragments):
    path = csv(tmp_path, "t, q1, q2\n" + text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy overflow on the way to the refusal
        with pytest.raises(ConfigError) as info:
            SampledReference.from_csv(path)
    message = str(info.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message, message


def test_samples_closer_than_the_minimum_are_refused_in_python():
    t = np.array([0.0, MIN_SPACING / 2, 1.0])
    with pytest.raises(ConfigError, match="apart"):
        SampledReference(t, np.zeros(3))
    ok = SampledReference(np.array([0.0, MIN_SPACING, 1.0]), np.array([0.0, 1e-6, 0.0]))
    assert np.all(np.isfinite(ok.sample_many(np.linspace(0, 1, 11))[2]))


def test_close_csv_samples_on_the_command_line(tmp_path, capsys):
    path = csv(tmp_path, "0, 0, 0\n1e-300, 1, 1\n2, 0, 0\n")
    code, _, err = run_cli(
        [*SIMULATE, "--reference", str(path), "--out", str(tmp_path / "o")], capsys
    )
    assert_one_line_error(code, err, "ref.csv", "1e-06 s apart")
    assert not (tmp_path / "o").exists()


def test_csv_not_starting_at_zero_on_the_command_line(tmp_path, capsys):
    path = csv(tmp_path, "t, q1, q2\n0.25, 0, 0\n2, 1, 1\n")
    code, _, err = run_cli(
        [*SIMULATE, "--reference", str(path), "--out", str(tmp_path / "o")], capsys
    )
    assert_one_line_error(code, err, "ref.csv", "starts at t = 0.25 s")


def test_rows_of_unequal_length_are_located(tmp_path):
    path = csv(tmp_path, "t, q1\n# c\n0, 0\n\n1, 1, 2\n")
    with pytest.raises(ConfigError, match=r"ref\.csv:5.*3 columns, the rows before it 2"):
        SampledReference.from_csv(path)


def test_csv_over_the_memory_budget_is_refused_before_parsing(tmp_path, monkeypatch):
    # A bad row at the end: a parse would report it, the size check comes first.
    rows = "".join(f"{i * 1e-3}, 0.1, 0.2\n" for i in range(2000))
    path = csv(tmp_path, "t, q1, q2\n" + rows + "oops\n")
    monkeypatch.setenv(MEMORY_ENV, "64K")
    with pytest.raises(SizeLimitError) as info:
        SampledReference.from_csv(path)
    assert "2001 rows of 3 columns" in str(info.value) and "fewer rows" in str(info.value)
    monkeypatch.delenv(MEMORY_ENV)
    with pytest.raises(ConfigError, match=r"ref\.csv:2002"):
        SampledReference.from_csv(path)


def test_csv_over_the_memory_budget_on_the_command_line(tmp_path, capsys, monkeypatch):
    rows = "".join(f"{i * 1e-3}, 0.1, 0.2\n" for i in range(2000))
    path = csv(tmp_path, rows)
    monkeypatch.setenv(MEMORY_ENV, "64K")
    code, _, err = run_cli(
        [*SIMULATE, "--reference", str(path), "--out", str(tmp_path / "o")], capsys
    )
    assert_one_line_error(code, err, "ref.csv", "of memory", MEMORY_ENV)


def test_a_csv_read_by_numpy_equals_its_rows(tmp_path):
    t = np.linspace(0.0, 1.0, 7)
    p = np.column_stack((np.sin(t), t**2))
    rows = np.column_stack((t, p)).tolist()
    lines = ["# a comment", "t, q1, q2", ""] + [f" {a!r} , {b!r},{c!r}  # row" for a, b, c in rows]
    ref = SampledReference.from_csv(csv(tmp_path, "\n".join(lines) + "\n   \n"))
    assert ref.t0 == 0.0 and ref.t1 == 1.0
    np.testing.assert_array_equal(ref.spline.x, t)  # every row, read exactly
    np.testing.assert_allclose(ref.spline(t), p, rtol=0, atol=1e-15)


# --- URDF magnitudes -------------------------------------------------------------------------

VALID = chain_urdf(2, name="chain2")


@pytest.mark.parametrize(
    "old, new, fragments",
    [
        (
            '<mass value="0.1"/>',
            '<mass value="1e300"/>',
            ('mass value="1e300"', f"<= {MAX_MASS:g}"),
        ),
        ('<mass value="0.1"/>', f'<mass value="{2 * MAX_MASS:g}"/>', ("mass", "kg")),
        ('ixx="', 'ixx="1e300" a="', ('ixx="1e300"', f"+-{MAX_INERTIA:g} kg m^2")),
        (
            '<origin xyz="0 0 -0.05"/>',
            '<origin xyz="0 0 1e300"/>',
            ('xyz="0 0 1e300"', f"+-{MAX_LENGTH:g} m"),
        ),
    ],
)
def test_huge_urdf_values_are_refused_naming_the_link(tmp_path, capsys, old, new, fragments):
    assert old in VALID
    urdf = VALID.replace(old, new, 1)
    with pytest.raises(ModelError) as info:
        load_arm(urdf)
    assert "link0" in str(info.value) or "joint1" in str(info.value)
    for fragment in fragments:
        assert fragment in str(info.value), str(info.value)
    path = tmp_path / "arm.urdf"
    path.write_text(urdf)
    code, _, err = run_cli(
        ["simulate", "--robot", str(path), "--quiet", "--out", str(tmp_path / "o")], capsys
    )
    assert_one_line_error(code, err, fragments[0])


def test_a_mass_at_the_bound_loads():
    arm = load_arm(VALID.replace('<mass value="0.1"/>', f'<mass value="{MAX_MASS:g}"/>', 1))
    assert arm.model.inertias[1].mass == MAX_MASS


# --- Plant magnitudes ------------------------------------------------------------------------


@pytest.mark.parametrize("mass", [*HUGE, -1.0, 2 * MAX_MASS])
def test_payload_mass_is_bounded(mass):
    with pytest.raises(ConfigError, match="payload mass"):
        Payload(mass, "tool")


def test_payload_offset_and_inertia_are_bounded():
    with pytest.raises(ConfigError, match="payload offset"):
        Payload(1.0, "tool", offset=(0.0, 0.0, 2 * MAX_LENGTH))
    with pytest.raises(ConfigError, match="payload inertia"):
        Payload(1.0, "tool", inertia=(2 * MAX_INERTIA, 1, 1, 0, 0, 0))
    assert Payload(MAX_MASS, "tool").mass == MAX_MASS


@pytest.mark.parametrize("value", HUGE)
@pytest.mark.parametrize(
    "make",
    [
        lambda v: Friction(viscous=(0.1, v)),
        lambda v: Friction(coulomb=v),
        lambda v: SinusoidalDisturbance(amplitude=(v, 0.0)),
        lambda v: SinusoidalDisturbance(offset=v),
    ],
    ids=["viscous", "coulomb", "amplitude", "offset"],
)
def test_friction_and_disturbance_are_bounded(make, value):
    with pytest.raises(ConfigError):
        make(value)


def test_the_torque_caps_are_the_bounds():
    assert Friction(viscous=MAX_VISCOUS, coulomb=MAX_TORQUE).coulomb == (MAX_TORQUE,)
    with pytest.raises(ConfigError, match=re.escape(f"within +-{MAX_TORQUE:g} N m")):
        SinusoidalDisturbance(amplitude=2 * MAX_TORQUE)
    with pytest.raises(ConfigError):  # a sweep's scale cannot take it past the cap either
        SinusoidalDisturbance(amplitude=1.0).scaled(2 * MAX_TORQUE)


@pytest.mark.parametrize(
    "table, fragment",
    [
        ("[[plant.payloads]]\nmass = 1e300\nframe = 'tool'\n", "payload mass"),
        ("[[plant.payloads]]\nmass = inf\nframe = 'tool'\n", "payload mass"),
        ("[[plant.payloads]]\nmass = nan\nframe = 'tool'\n", "payload mass"),
        ("[plant.friction]\ncoulomb = 1e300\n", "coulomb"),
        ("[plant.disturbance]\namplitude = 1e300\n", "amplitude"),
    ],
)
def test_huge_toml_plant_values_are_refused(tmp_path, capsys, table, fragment):
    path = tmp_path / "run.toml"
    path.write_text(table)
    code, _, err = run_cli([*SIMULATE, "--config", str(path), "--out", str(tmp_path / "o")], capsys)
    assert_one_line_error(code, err, fragment)
    assert not (tmp_path / "o").exists()


def test_a_huge_grid_payload_is_refused(tmp_path, capsys):
    """The point's run is refused with the bound (it used to diverge with NaN at tick 0)."""
    arm = dp.load_arm("two_link_planar")
    with pytest.raises(ConfigError, match=re.escape(f"must be <= {MAX_MASS:g} kg")):
        point_spec(dp.paper_simulation(), arm, {"controller": "pd", "payload": 1e300})
    code = main(
        [
            "sweep",
            "--robot",
            "two_link_planar",
            "--controllers",
            "pd",
            "--duration",
            "0.01",
            "--quiet",
            "--grid",
            "payload=1e300",
            "--out",
            str(tmp_path / "s"),
        ]
    )
    out, err = capsys.readouterr()  # refused before any run: one line, exit status 2
    assert code == 2 and f"payload mass = 1e+300 is invalid: must be <= {MAX_MASS:g} kg" in err
    assert "diverged" not in out + err and "nan" not in (out + err).lower()


# --- Controller aliases ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "names, fragment",
    [
        (("dobac", "controller1"), "'dobac' and 'controller1', both 'controller1'"),
        (("pd", "pd"), "'pd' twice"),
    ],
)
def test_a_controller_given_twice_under_any_name_is_refused(names, fragment):
    with pytest.raises(ConfigError, match=fragment):
        dp.RunSpec(controllers=names)


def test_an_alias_given_twice_on_the_command_line(tmp_path, capsys):
    code, _, err = run_cli(
        [
            "simulate",
            "--robot",
            "two_link_planar",
            "--controllers",
            "dobac,controller1",
            "--quiet",
            "--out",
            str(tmp_path / "o"),
        ],
        capsys,
    )
    assert_one_line_error(code, err, "'dobac' and 'controller1'")


# --- The size refusal's advice ---------------------------------------------------------------


def test_the_size_refusal_names_the_setting_that_thins_the_run(capsys, monkeypatch):
    monkeypatch.setenv(MEMORY_ENV, "256M")
    code, _, err = run_cli(
        ["simulate", "--robot", "two_link_planar", "--duration", "400", "--quiet"], capsys
    )
    assert_one_line_error(
        code,
        err,
        "[simulation] record_every = ",
        "in the TOML file",
        "simulate(record_every=",
        "metrics then being over the kept ticks",
        "--record-every thins the saved files only",
    )
    with pytest.raises(SizeLimitError, match="RunSpec.record_every"):
        dp.paper_simulation().with_duration(400.0).check_size(dp.load_arm("two_link_planar"))
