"""Reproduce the simulation study of Liang et al. (2023), Sec. 4.1 (Figs. 2-6).

The same as `dobac-pin paper simulation` (dobac_pin/cli/paper.py), which an installed
package offers without this folder: Controllers 1 and 2, `pd` and `oracle` on the 2-DOF
arm with the paper's gains, Mz, mu and sigma over the last 20 s beside the paper's Mz,
and into --out metrics.json, one .npz per run, the figures and report.html.

    python scenarios/paper_simulation.py --out out/paper_simulation
"""

from __future__ import annotations

import sys

from dobac_pin.cli import main as dobac_pin


def main(argv: list[str] | None = None) -> int:
    return dobac_pin(["paper", "simulation", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
