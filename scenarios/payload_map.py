"""Heat maps of Mz over payload x disturbance amplitude, Controllers 1 and 2, 2-DOF arm.

The paper simulation (Sec. 4.1) with a point payload at the arm's tool frame (0 to 1.5 kg,
unknown to the controller) and the disturbance torque scaled by 0.5 to 3, run as one
resumable sweep (dobac_pin.sweep: a process pool, records streamed to results.jsonl).
Writes into --out: results.jsonl, metrics.json and payload_map.png.

    python scenarios/payload_map.py --out out/payload_map
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dobac_pin.io import write_atomic, write_json  # noqa: E402
from dobac_pin.studies import paper_point, sweep  # noqa: E402
from dobac_pin.viz.plots import STYLE, display_label  # noqa: E402

PAYLOADS = (0.0, 0.5, 1.0, 1.5)  # [kg]
DISTURBANCES = (0.5, 1.0, 2.0, 3.0)  # scale on [3 sin t, 0.2 sin t] N m
CONTROLLERS = ("controller1", "controller2")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/payload_map"))
    parser.add_argument("--duration", type=float, default=40.0, help="[s] (default 40)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    parser.add_argument("--no-show", action="store_true", help="(figures are only written)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if not args.duration > 0:
        parser.error(f"--duration must be > 0, got {args.duration}")
    window = min(20.0, args.duration / 2)
    grid = [
        {
            "controller": c,
            "payload": p,
            "disturbance": d,
            "duration": args.duration,
            "window": window,
        }
        for c in CONTROLLERS
        for p in PAYLOADS
        for d in DISTURBANCES
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    records = sweep(
        paper_point,
        grid,
        out=args.out / "results.jsonl",
        max_workers=args.workers,
        progress=not args.quiet,
    )
    failed = [r for r in records if "error" in r]
    if failed:
        print(f"{len(failed)} runs failed, e.g. {failed[0]['error']}", file=sys.stderr)
        return 1
    mz = {c: np.zeros((len(PAYLOADS), len(DISTURBANCES))) for c in CONTROLLERS}
    for rec in records:
        p = rec["params"]
        mz[p["controller"]][PAYLOADS.index(p["payload"]), DISTURBANCES.index(p["disturbance"])] = (
            max(rec["result"]["Mz"])
        )
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
        vmax = max(m.max() for m in mz.values())
        norm = matplotlib.colors.LogNorm(vmin=min(m.min() for m in mz.values()), vmax=vmax)
        for ax, c in zip(axes, CONTROLLERS, strict=True):
            im = ax.imshow(mz[c], origin="lower", cmap="viridis", norm=norm, aspect="auto")
            ax.set_xticks(range(len(DISTURBANCES)), [f"{d:g}" for d in DISTURBANCES])
            ax.set_yticks(range(len(PAYLOADS)), [f"{p:g}" for p in PAYLOADS])
            ax.set_xlabel("disturbance amplitude [x paper's]")
            ax.set_ylabel("payload at the tool [kg]")
            ax.set_title(display_label(c))
            ax.grid(False)
            for i in range(len(PAYLOADS)):
                for j in range(len(DISTURBANCES)):
                    ax.text(
                        j,
                        i,
                        f"{mz[c][i, j]:.2g}",
                        ha="center",
                        va="center",
                        fontsize=8,
                        color="w" if mz[c][i, j] < 0.3 * vmax else "k",
                    )
        fig.colorbar(im, ax=axes, label=f"max over joints of Mz, last {window:g} s [rad, log]")
        fig.suptitle("Mz over payload x disturbance, 2-DOF arm (Sec. 4.1 study)")
        write_atomic(args.out / "payload_map.png", lambda f: fig.savefig(f, format="png"))
        plt.close(fig)
    write_json(
        args.out / "metrics.json",
        {
            "scenario": "payload_map",
            "window_s": window,
            "duration_s": args.duration,
            "payloads_kg": list(PAYLOADS),
            "disturbance_scales": list(DISTURBANCES),
            "max_Mz": {c: mz[c].tolist() for c in CONTROLLERS},
        },
    )
    print(
        "max Mz [rad], rows payload "
        + ", ".join(f"{p:g}" for p in PAYLOADS)
        + " kg; columns disturbance x"
        + ", ".join(f"{d:g}" for d in DISTURBANCES)
    )
    for c in CONTROLLERS:
        print(f"{c}:\n" + "\n".join("  " + "  ".join(f"{x:9.3g}" for x in row) for row in mz[c]))
    print(f"wrote {args.out}/results.jsonl, metrics.json, payload_map.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
