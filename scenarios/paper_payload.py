"""Reproduce the single-link payload study of Liang et al. (2023), Sec. 4.2 (Figs. 8-14).

The same as `dobac-pin paper payload` (dobac_pin/cli/paper.py), which an installed
package offers without this folder: the four controllers on the single-link rig with a
tip payload of 0, 0.5 and 1 kg that the controller's nominal model does not include,
the indices over the last 20 s of 40 s, and into --out metrics.json, one .npz per run,
the figures and report.html.

    python scenarios/paper_payload.py --out out/paper_payload
"""

from __future__ import annotations

import sys

from dobac_pin.cli import main as dobac_pin


def main(argv: list[str] | None = None) -> int:
    return dobac_pin(["paper", "payload", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
