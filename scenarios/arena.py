"""The controller arena: DOBAC against the controllers practitioners use (docs/arena.md).

The same as `dobac-pin arena` (dobac_pin/cli/arena.py), which an installed package offers
without this folder: pd, ctc, mob, adrc, dob, dobac, dobac_model and oracle on the paper's
2-DOF arm, the 1-DOF rig with 1 kg, UR5 and Panda, under ideal sensing, realistic sensing,
and realistic sensing with 1 kg at the tool and a 20 % inertial error, each arm's gains
the same for every controller; and the encoder study (Mz of dobac_model against the
encoder's counts and the delay). Into --out: arena.jsonl (resumable), arena.md, arena.csv,
arena_heatmap.png, encoder.png and report.html.

    python scenarios/arena.py --out out/arena
"""

from __future__ import annotations

import sys

from dobac_pin.cli import main as dobac_pin


def main(argv: list[str] | None = None) -> int:
    return dobac_pin(["arena", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
