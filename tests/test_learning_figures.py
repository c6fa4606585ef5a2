"""The learning figures: honest axes on the learning curve (a flat curve is drawn flat,
no offset on a tick label, whole episodes), and the learned map drawing the result's own
arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dobac_pin.sim.metrics import window_mask
from dobac_pin.sim.result import SimulationResult
from dobac_pin.viz.learned_map import FIGURE as MAP
from dobac_pin.viz.learned_map import LearnedMap
from dobac_pin.viz.learning import FIGURE, FRACTION_SPAN, MZ_SPAN, PANELS, plot_learning_curve
from tests.figure_capture import Captured, simulate

KEYS = [key for key, _, _ in PANELS]


def curve(scale, episodes: int = 5) -> list[dict]:
    """A hand-made learning curve: every panel's value times ``scale(episode)``."""
    base = {
        "Mz_max": 0.18,
        "estimate_rel_rms_max": 0.6,
        "actor_share": 0.3,
        "actor_of_truth": 0.25,
        "wa_norm": 7.0,
        "wc_norm": 40.0,
    }
    return [
        {"episode": e, **{k: v * scale(e) for k, v in base.items()}} for e in range(1, episodes + 1)
    ]


def drawn(monkeypatch, tmp_path, curves, **kw):
    figures = Captured.install(monkeypatch)
    plot_learning_curve(curves, tmp_path / FIGURE, **kw)
    fig = figures[FIGURE]
    fig.canvas.draw()
    return dict(zip(KEYS, fig.axes, strict=True))


def share_of_axis(ax) -> float:
    """The fraction of the value axis the axis' lines span (in its scale)."""
    values = np.concatenate([line.get_ydata() for line in ax.get_lines()])
    lo, hi = ax.get_ylim()
    f = np.log if ax.get_yscale() == "log" else (lambda x: x)
    return float((f(values.max()) - f(values.min())) / (f(hi) - f(lo)))


def test_a_curve_that_varies_by_1e8_relative_is_drawn_flat_with_no_offset(monkeypatch, tmp_path):
    axes = drawn(monkeypatch, tmp_path, {"controller1": curve(lambda e: 1 + 1e-8 * e)})
    for key, ax in axes.items():
        assert ax.yaxis.get_offset_text().get_text() == "", key  # no "+1.8e-1" offset label
        assert share_of_axis(ax) < 1e-4, key  # across less than a ten-thousandth of it
        lo, hi = ax.get_ylim()
        if key == "Mz_max":
            assert ax.get_yscale() == "log"
            assert hi / lo >= MZ_SPAN * (1 - 1e-9)
        else:
            assert ax.get_yscale() == "linear"
            assert ax.yaxis.get_major_formatter().get_useOffset() is False
            value = float(ax.get_lines()[0].get_ydata()[0])
            assert hi - lo >= 1e-3 * abs(value) * (1 - 1e-9)
    for key in ("estimate_rel_rms_max", "actor_share", "actor_of_truth"):
        lo, hi = axes[key].get_ylim()
        assert hi - lo >= FRACTION_SPAN * (1 - 1e-9)  # a fraction's axis: at least 0.1 of 0..1


def test_a_curve_that_halves_fills_its_axes(monkeypatch, tmp_path):
    axes = drawn(monkeypatch, tmp_path, {"controller1": curve(lambda e: 2.0 ** (-(e - 1) / 4))})
    for key, ax in axes.items():
        assert share_of_axis(ax) > 0.5, key  # the honest span does not flatten a real change


def test_the_episodes_are_whole_numbers_and_the_legend_says_last_over_best(monkeypatch, tmp_path):
    figures = Captured.install(monkeypatch)
    records = curve(lambda e: 1.0, episodes=3)
    plot_learning_curve({"controller1": records}, tmp_path / FIGURE, ratios={"controller1": 1.1})
    fig = figures[FIGURE]
    fig.canvas.draw()
    ax = fig.axes[3]  # a bottom panel: its ticks are labelled
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)
    labels = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
    assert any("last / best Mz 1.1" in text for text in labels)


def test_a_learned_map_residual_is_0_on_the_truth_and_1_at_zero():
    t = np.linspace(0, 1, 11)
    truth = np.column_stack([np.sin(t), np.cos(t)])
    assert np.allclose(LearnedMap(t, truth.copy(), truth).residual(), 0.0)
    assert np.allclose(LearnedMap(t, np.zeros_like(truth), truth).residual(), 1.0)
    assert math.isnan(LearnedMap(t, truth, np.zeros_like(truth)).residual()[0])


@pytest.fixture(scope="module")
def two_episodes(tmp_path_factory):
    """simulate --episodes 2 of Controller 1 beside pd (which learns nothing), every tick
    kept in the files, its learned map captured."""
    out = tmp_path_factory.mktemp("episodes")
    mp = pytest.MonkeyPatch()
    figures = Captured.install(mp)
    try:
        code, _, err, metrics = simulate(
            "two_link_planar",
            out,
            "--controllers",
            "dobac,pd",
            "--duration",
            "1",
            "--episodes",
            "2",
            "--record-every",
            "1",
        )
    finally:
        mp.undo()
    assert code == 0, err
    return out, figures, metrics


def test_the_learned_map_draws_the_last_episodes_f_hat_and_true_f_plus_d(two_episodes):
    out, figures, metrics = two_episodes
    fig = figures[MAP]
    result = SimulationResult.load(out / "dobac.npz")
    m = window_mask(result, metrics["window_s"])
    axes = fig.axes
    assert len(axes) == result.nv  # one column: pd learns nothing and has none
    for j, ax in enumerate(axes):
        truth, f_hat = ax.get_lines()
        np.testing.assert_array_equal(truth.get_xdata(), result.t[m])
        np.testing.assert_array_equal(truth.get_ydata(), result.lumped_true[m, j])
        np.testing.assert_array_equal(f_hat.get_ydata(), result.f_hat[m, j])
        assert ax.get_title(loc="left").startswith(f"dobac, {result.joint_names[j]}: residual ")
    assert (out / MAP).is_file() and (out / FIGURE).is_file()
    assert "learning_map.png" in (out / "report.html").read_text()


def test_an_ilc_run_is_drawn_in_the_mz_panel_alone(monkeypatch, tmp_path):
    """ILC learns a table of the task's time, not a map of the state: its curve is in the
    Mz panel only (its actor share and weights would be a row of zeros), while an actor
    learner beside it is in every panel."""
    curves = {"ilc": curve(lambda e: 1.0 / e), "controller1": curve(lambda e: 1.0)}
    axes = drawn(monkeypatch, tmp_path, curves)
    assert len(axes["Mz_max"].get_lines()) == 2
    for key in KEYS[1:]:
        assert len(axes[key].get_lines()) == 1, key


def test_only_an_actor_has_a_learned_map():
    """The learned-map figure draws an actor's f_hat: every learner of the registry but
    the ILC ones, whose table is indexed by the task's time."""
    from dobac_pin.control.registry import REGISTRY

    maps = {name for name, entry in REGISTRY.items() if entry.learns_a_map}
    learners = {name for name, entry in REGISTRY.items() if entry.learns}
    assert learners - maps == {"ilc", "ilc_pd"} and "controller1" in maps
    # model-aware DOBAC's actor carries f + d + M^-1 (C v + G): not drawn against f + d
    drawn = {name for name, entry in REGISTRY.items() if entry.draws_a_map}
    assert maps - drawn == {"dobac_model"} and {"controller1", "dobac_eso"} <= drawn


def test_a_figure_of_ilc_runs_alone_says_the_actor_panels_are_empty(monkeypatch, tmp_path):
    axes = drawn(monkeypatch, tmp_path, {"ilc": curve(lambda e: 1.0 / e)})
    assert len(axes["Mz_max"].get_lines()) == 1
    for key in KEYS[1:]:
        assert not axes[key].get_lines(), key
        assert "learns an actor" in axes[key].texts[0].get_text()
