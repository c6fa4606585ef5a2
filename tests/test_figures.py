"""The default figures: every legend and note inside the figure, pd draws no estimate,
runs whose curves coincide get told apart, the paper's Mz drawn on the paper runs, and
long series drawn decimated with their peaks kept."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from figure_capture import Captured, simulate
from matplotlib.backends.backend_agg import FigureCanvasAgg

import dobac_pin as dp
from dobac_pin.sim.result import ARRAYS
from dobac_pin.viz import layout, plots

PAPER_MZ = dp.paper_simulation().paper["Mz"]
SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(scope="module")
def four_controllers(tmp_path_factory):
    """`simulate --robot two_link_planar` (the paper's study: controller1, controller2, pd,
    oracle) for 1 s: the figures it saved, by file name."""
    out = tmp_path_factory.mktemp("figures") / "two_link"
    with pytest.MonkeyPatch.context() as mp:
        figures = Captured.install(mp)
        code, *_ = simulate("two_link_planar", out, "--duration", "1")
    assert code == 0
    return figures


def renderer(fig):
    """A renderer for a saved (closed) figure."""
    return FigureCanvasAgg(fig).get_renderer()


def notes(fig) -> list[str]:
    return [t.get_text() for t in fig.texts if t is not fig._suptitle]


def inside(fig, artist) -> bool:
    box = artist.get_window_extent(renderer(fig))
    w, h = fig.bbox.width, fig.bbox.height
    return box.x0 >= 0 and box.y0 >= 0 and box.x1 <= w + 0.5 and box.y1 <= h + 0.5


def test_the_standard_set_is_drawn(four_controllers):
    assert sorted(four_controllers) == [
        "errors.png",
        "estimate.png",
        "inputs.png",
        "learning.png",
        "tracking.png",
    ]


@pytest.mark.parametrize(
    "name", ["errors.png", "estimate.png", "inputs.png", "learning.png", "tracking.png"]
)
def test_legends_titles_and_notes_lie_inside_the_figure(four_controllers, name):
    fig = four_controllers[name]
    assert fig.legends, "one figure legend"
    for artist in [*fig.legends, *fig.texts, fig._suptitle]:
        assert inside(fig, artist), artist
    r = renderer(fig)
    legend = fig.legends[0].get_window_extent(r)
    for ax in fig.axes:  # the legend sits above every axis, titles included
        assert ax.get_tightbbox(r).y1 <= legend.y0 + 0.5


def test_pd_and_a_negligible_estimate_draw_no_estimate(four_controllers):
    """pd estimates nothing; Controller 2's f_hat (the actor alone, no observer) leaves a
    relative RMS error of about 1: neither is drawn as an "estimate", a note says so."""
    fig = four_controllers["estimate.png"]
    for ax in fig.axes:
        labels = [line.get_label() for line in ax.get_lines()]
        assert labels == [
            "true f + d",
            "estimate, Controller 1 (DOBAC)",
            "estimate, oracle (true f + d)",
        ]
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert not any("PD" in t or "Controller 2" in t for t in legend)
    (note,) = notes(fig)
    assert "no estimate drawn for controller2 (" in note and "pd" in note


def paper_lines(fig) -> dict[str, list[float]]:
    """The y of each horizontal "paper Mz" line, by label, over the figure's axes."""
    found: dict[str, list[float]] = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            if "paper Mz" in line.get_label():
                y = np.unique(line.get_ydata())
                assert len(y) == 1  # horizontal
                found.setdefault(line.get_label(), []).append(float(y[0]))
    return found


def expected_paper_lines() -> dict[str, list[float]]:
    return {
        f"± paper Mz, {plots.display_label(k)}": sorted(s * m for m in mz for s in (1, -1))
        for k, mz in PAPER_MZ.items()
    }


def test_the_paper_study_figure_draws_the_papers_mz(four_controllers):
    found = paper_lines(four_controllers["errors.png"])
    assert {k: sorted(v) for k, v in found.items()} == expected_paper_lines()


def test_the_paper_scenario_draws_the_papers_mz(tmp_path, monkeypatch):
    figures = Captured.install(monkeypatch)
    path = SCENARIOS / "paper_simulation.py"
    spec = importlib.util.spec_from_file_location("paper_simulation", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["paper_simulation"] = module
    spec.loader.exec_module(module)
    assert module.main(["--out", str(tmp_path), "--duration", "1", "--no-show", "--quiet"]) == 0
    found = paper_lines(figures["errors.png"])
    assert {k: sorted(v) for k, v in found.items()} == expected_paper_lines()
    # on the zoom column (the metric window), where Mz is measured
    window_axes = figures["errors.png"].axes[1::2]
    assert all(any("paper Mz" in ln.get_label() for ln in ax.get_lines()) for ax in window_axes)


def test_no_paper_lines_for_runs_the_paper_does_not_name(tmp_path, monkeypatch):
    figures = Captured.install(monkeypatch)
    runs = {"dobac": fake("dobac", 500, 2, np.sin), "pd": fake("pd", 500, 2, np.cos)}
    plots.plot_errors(runs, tmp_path / "errors.png", window=1.0, paper_mz=PAPER_MZ)
    assert paper_lines(figures["errors.png"]) == {}


def fake(controller: str, n: int, nv: int, wave, seed: int = 0) -> dp.SimulationResult:
    """A result of n samples over 10 s whose z1 (and every other series) is wave(t)."""
    t = np.linspace(0.0, 10.0, n, endpoint=False)
    col = np.asarray(wave(t), dtype=float)
    arrays = {name: np.tile(col[:, None], (1, nv)) for name in ARRAYS}
    for name in ("t", "value", "wa_norm", "wc_norm"):
        arrays[name] = t if name == "t" else col.copy()
    arrays["saturated"] = np.zeros(n, dtype=bool)
    return dp.SimulationResult(
        **arrays, controller=controller, dt=10.0 / n, joint_names=tuple(f"j{k}" for k in range(nv))
    )


def test_decimate_keeps_every_peak_and_the_time_order():
    rng = np.random.default_rng(1)
    t = np.arange(80_000) * 5e-4
    y = rng.normal(0.0, 1e-3, t.size)
    spikes = rng.choice(t.size, 7, replace=False)
    y[spikes] = np.linspace(2.0, 3.0, 7) * rng.choice([-1, 1], 7)
    td, yd = layout.decimate(t, y)
    assert len(td) <= layout.MAX_POINTS
    assert np.all(np.diff(td) >= 0)
    assert set(y[spikes]) <= set(yd)  # every spike is drawn
    assert yd.max() == y.max() and yd.min() == y.min()
    short = layout.decimate(t[:100], y[:100])
    assert np.array_equal(short[0], t[:100]) and np.array_equal(short[1], y[:100])


def test_long_runs_are_drawn_decimated_with_their_peaks(tmp_path):
    n = 80_000
    peak = np.zeros(n)
    peak[54_321] = 0.25  # one sample: a line drawn with a stride could miss it
    result = fake("dobac", n, 1, lambda t: 0.01 * np.sin(t) + peak)
    with pytest.MonkeyPatch.context() as mp:
        figures = Captured.install(mp)
        plots.plot_errors({"dobac": result}, tmp_path / "errors.png", window=4.0)
    for ax in figures["errors.png"].axes:
        for line in ax.get_lines():
            assert len(line.get_xdata()) <= layout.MAX_POINTS
    full = figures["errors.png"].axes[0].get_lines()[0]
    assert np.max(full.get_ydata()) == pytest.approx(0.25 + 0.01 * np.sin(result.t[54_321]))


def test_coinciding_runs_get_distinct_styles_and_a_note(tmp_path):
    ac = fake("ac", 2000, 2, np.sin)
    pd = fake("pd", 2000, 2, lambda t: np.sin(t) * (1 + 1e-5))
    with pytest.MonkeyPatch.context() as mp:
        figures = Captured.install(mp)
        plots.plot_errors({"ac": ac, "pd": pd}, tmp_path / "errors.png")
    fig = figures["errors.png"]
    a, p = fig.axes[0].get_lines()
    assert (a.get_linestyle(), a.get_linewidth()) != (p.get_linestyle(), p.get_linewidth())
    assert a.get_zorder() > p.get_zorder()  # the thin dashed line on top of pd's band
    assert any("ac and pd differ by 1e-05" in t for t in notes(fig))


def test_distinct_runs_get_no_note(tmp_path):
    with pytest.MonkeyPatch.context() as mp:
        figures = Captured.install(mp)
        plots.plot_errors(
            {"ac": fake("ac", 500, 1, np.sin), "pd": fake("pd", 500, 1, np.cos)},
            tmp_path / "errors.png",
        )
    assert notes(figures["errors.png"]) == []


def test_a_long_chain_draws_the_joints_with_the_largest_error(tmp_path, monkeypatch):
    """200 joints: each figure draws MAX_JOINT_AXES of them, those with the largest |z1|,
    and says so in its title."""
    figures = Captured.install(monkeypatch)
    nv = 200
    run = fake("dobac", 400, nv, np.sin)
    run.z1 = run.z1 * np.linspace(0.01, 1.0, nv)  # the last joints err the most
    plots.standard_figures({"dobac": run}, tmp_path)
    largest = list(range(nv - plots.MAX_JOINT_AXES, nv))
    assert plots.shown_joints({"dobac": run}) == largest
    for name in ("tracking.png", "errors.png", "estimate.png", "inputs.png"):
        fig = figures[name]
        titles = [ax.get_title(loc="left") for ax in fig.axes if ax.get_title(loc="left")]
        assert titles == [f"j{k}" for k in largest], name
        assert f"{plots.MAX_JOINT_AXES} of {nv} joints" in fig._suptitle.get_text()


def test_names_that_look_like_mathtext_are_drawn_as_text(tmp_path, monkeypatch):
    figures = Captured.install(monkeypatch)
    run = fake("dobac", 200, 2, np.sin)
    run.joint_names = ("j$\\frac$", "$x^$")  # broken mathtext: saving used to raise
    paths = plots.standard_figures({"dobac": run}, tmp_path)
    assert all(p.stat().st_size > 0 for p in paths)
    titles = [ax.get_title(loc="left") for ax in figures["tracking.png"].axes[::2]]
    assert titles == ["j$\\frac$", "$x^$"]


def test_a_flat_curve_is_drawn_flat_with_plain_tick_labels():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([1, 2, 3], 0.1834747 + 1e-8 * np.arange(3))  # changes of 1e-8: no learning
    layout.honest_axis(ax)
    lo, hi = ax.get_ylim()
    assert hi - lo >= layout.RESOLUTION * 0.1834747
    fig.canvas.draw()
    assert ax.yaxis.get_offset_text().get_text() == ""  # no "1e-8+1.834747e-1"
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels and all("e" not in x for x in labels)
    assert all(abs(float(x.replace("−", "-")) - 0.1835) < 1e-3 for x in labels)  # plain
    plt.close(fig)


def test_the_tracking_figure_shows_the_error_and_the_inputs_their_difference(four_controllers):
    tracking = four_controllers["tracking.png"]
    assert [ax.get_ylabel() for ax in tracking.axes[1::2]] == ["z1 [rad]"] * 2
    inputs = four_controllers["inputs.png"]
    right = inputs.axes[1::2]
    assert all(ax.get_ylabel().startswith("τ − τ_pd") for ax in right)
    assert all("[-]" not in ax.get_ylabel() for f in four_controllers.values() for ax in f.axes)


@pytest.mark.parametrize("n", [4001, 4002, 4003, 9999, 80_000])
def test_decimate_keeps_the_endpoints_bit_for_bit_and_every_bucket_extreme(n):
    rng = np.random.default_rng(n)
    t = np.arange(n) * 5e-4 + 0.1
    y = np.cumsum(rng.normal(0.0, 1e-3, n))
    td, yd = layout.decimate(t, y)
    assert 4 <= len(td) <= layout.MAX_POINTS
    assert (td[0], yd[0], td[-1], yd[-1]) == (t[0], y[0], t[-1], y[-1])  # exact samples
    assert np.all(np.diff(td) > 0)  # time order, no sample twice
    kept = np.searchsorted(t, td)
    assert np.array_equal(t[kept], td) and np.array_equal(y[kept], yd)  # samples, unchanged
    # between two points drawn, no sample lies outside what the line spans there:
    # every local extreme of a bucket is on the line
    gaps = np.diff(kept)
    assert gaps.max() <= 2 * -(-(n - 2) // ((layout.MAX_POINTS - 2) // 2))
    assert yd.max() == y.max() and yd.min() == y.min()


def test_decimate_keeps_a_one_sample_spike_at_either_end_and_refuses_too_few_points():
    y = np.zeros(10_000)
    y[1], y[-2] = 5.0, -5.0  # next to the endpoints
    td, yd = layout.decimate(np.arange(y.size, dtype=float), y, max_points=100)
    assert len(td) <= 100 and 5.0 in yd and -5.0 in yd
    assert (yd[0], yd[-1]) == (0.0, 0.0)
    with pytest.raises(ValueError, match="at least 4"):
        layout.decimate(np.arange(10.0), np.arange(10.0), max_points=3)


def test_the_standard_set_writes_its_five_files_and_nothing_else(tmp_path):
    runs = {"dobac": fake("dobac", 3000, 6, np.sin), "pd": fake("pd", 3000, 6, np.cos)}
    paths = plots.standard_figures(runs, tmp_path, window=2.0, prefix="ur5_")
    expected = [f"ur5_{name}" for name in plots.STANDARD_FIGURES]
    assert [p.name for p in paths] == expected
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(expected)  # no temp files
    from PIL import Image

    for path in paths:
        with Image.open(path) as image:
            assert image.format == "PNG" and image.mode in ("RGB", "RGBA")
            assert image.info["dpi"] == pytest.approx((110, 110), abs=0.01)
            assert image.info["Software"].startswith("Matplotlib")


def _plain_matplotlib(monkeypatch) -> None:
    """save_figure as matplotlib alone draws it: its own tick locator, title and label
    placement, and savefig (RGBA, zlib's default level)."""
    monkeypatch.setattr(layout, "InViewLocator", layout.MaxNLocator)
    monkeypatch.setattr(layout, "_fixed_titles", lambda fig: None)
    monkeypatch.setattr(layout, "_unlabelled_axes_unmeasured", lambda fig: None)
    monkeypatch.setattr(layout, "_write_png", lambda fig, f: fig.savefig(f, format="png"))


def _pixels(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGBA"))


@pytest.mark.parametrize(
    "wave",
    [
        np.sin,
        lambda t: 1.5 + 1e-6 * np.sin(t),  # an offset text ("+1.5") under each title
        lambda t: 3e-7 * np.cos(3 * t),  # a scale ("1e−7") under each title
    ],
    ids=["plain", "offset", "scale"],
)
def test_the_faster_figures_are_matplotlibs_pixel_for_pixel(tmp_path, monkeypatch, wave):
    """Every shortcut of save_figure (ticks only within the view, titles and empty labels
    left in place, RGB at zlib level 3) draws what matplotlib draws without them."""
    runs = {"dobac": fake("dobac", 2000, 3, wave), "pd": fake("pd", 2000, 3, np.cos)}
    fast = plots.standard_figures(runs, tmp_path / "fast", window=2.0, paper_mz=PAPER_MZ)
    with monkeypatch.context() as mp:
        _plain_matplotlib(mp)
        plain = plots.standard_figures(runs, tmp_path / "plain", window=2.0, paper_mz=PAPER_MZ)
    for a, b in zip(fast, plain, strict=True):
        assert np.array_equal(_pixels(a), _pixels(b)), a.name


def test_a_title_over_an_offset_text_is_lifted_clear_of_it(tmp_path, monkeypatch):
    """z1 = 1.5 + 1e-6 sin t: each value axis has an offset text at its top left, where
    the joint's title goes; matplotlib lifts the title over it (save_figure fixes
    only titles nothing can be under)."""
    from matplotlib.text import Text

    figures = Captured.install(monkeypatch)
    run = fake("dobac", 500, 2, lambda t: 1.5 + 1e-6 * np.sin(t))
    plots.plot_errors({"dobac": run}, tmp_path / "errors.png", window=2.0)
    fig = figures["errors.png"]
    r = renderer(fig)
    checked = 0
    for ax in fig.axes:
        offset = ax.yaxis.get_offset_text()
        assert offset.get_text(), "an offset on every value axis"
        names = {ax.get_title(loc=loc) for loc in ("left", "center", "right")} - {""}
        titles = [c for c in ax.get_children() if isinstance(c, Text) and c.get_text() in names]
        for title in titles:
            assert not title.get_window_extent(r).overlaps(offset.get_window_extent(r))
            checked += 1
    assert checked == 3  # two joints' titles and the zoom column's
