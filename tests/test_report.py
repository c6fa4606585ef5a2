"""report.html: the paper's figure order, one value per cell with the paper's ratio and a
flag, the estimate's error, and the result files as links."""

from __future__ import annotations

import json
import re

from dobac_pin.viz.report import FLAG_RATIO, WHY_ANCHOR, write_report

PNG = (  # a 1 x 1 PNG
    b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x06\x00\x00\x00"
    b"\x1f\x15\xc4\x89\x00\x00\x00\rIDATx\x9cc\xf8\x0f\x00\x00\x01\x01\x00\x05\x18\xd8N\x00"
    b"\x00\x00\x00IEND\xaeB`\x82"
)


def _folder(tmp_path):
    runs = {
        "controller1": {
            "controller": "controller1",
            "Mz": [0.001, 0.0063],
            "mu": [1, 2],
            "sigma": [1, 2],
            "estimate_rel_rms": [0.16, 0.17],
            "file": "c1.npz",
        },
        "controller2": {
            "controller": "controller2",
            "Mz": [0.0078, 0.0395],
            "mu": [1, 2],
            "sigma": [1, 2],
            "estimate_rel_rms": [1.0, 0.99],
            "file": "c2.npz",
        },
    }
    paper = {"Mz": {"controller1": [0.0009, 0.0058], "controller2": [0.0021, 0.0103]}}
    metrics = {"runs": runs, "paper": paper, "joints": ["joint1", "joint2"]}
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    for name in ("learning", "inputs", "errors", "estimate", "tracking", "zeta"):
        (tmp_path / f"{name}.png").write_bytes(PNG)
    (tmp_path / "c1.npz").write_bytes(b"x")
    return tmp_path


def test_the_figures_come_in_the_papers_order(tmp_path):
    page = write_report(_folder(tmp_path)).read_text()
    shown = re.findall(r"<figcaption>(\w+)\.png</figcaption>", page)
    assert shown == ["tracking", "errors", "estimate", "inputs", "learning", "zeta"]


def test_each_mz_cell_holds_one_value_its_paper_value_and_the_ratio(tmp_path):
    page = write_report(_folder(tmp_path)).read_text()
    assert "paper Mz</th>" not in page
    cells = re.findall(
        r"<td>([0-9.e-]+)<span class='paper'>paper ([0-9.e-]+) &middot; "
        r"&times;([0-9.]+)(.*?)</span></td>",
        page,
    )
    assert len(cells) == 4
    for value, ref, ratio, flag in cells:
        assert abs(float(ratio) - float(value) / float(ref)) < 0.05 * float(ratio)
        assert (f"#{WHY_ANCHOR}" in flag) == (float(value) / float(ref) >= FLAG_RATIO)
    assert sum("why" in c[3] for c in cells) == 2  # Controller 2, 3.7 and 3.8 times


def test_the_estimate_error_and_the_result_files(tmp_path):
    page = write_report(_folder(tmp_path)).read_text()
    assert "estimate error" in page and "<td>0.16</td>" in page
    assert '<a href="c1.npz">c1.npz</a>' in page
