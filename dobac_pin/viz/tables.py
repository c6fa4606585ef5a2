"""Text tables of a run's metrics, as the command line and the scenarios print them."""

from __future__ import annotations

from collections.abc import Iterable, Mapping


def fmt_vector(values: Iterable[float], spec: str = ".4g") -> str:
    return "(" + ", ".join(format(x, spec) for x in values) + ")"


def metrics_table(
    runs: Mapping[str, dict], paper: Mapping[str, Iterable[float]] | None = None,
    joints: Iterable[str] | None = None,
) -> str:  # fmt: skip
    """Mz, mu and sigma per joint, one block each, a row per run; the paper's Mz beside."""
    first = next(iter(runs.values()))
    nv = len(first["Mz"])
    names = list(joints) if joints is not None else [f"joint {j + 1}" for j in range(nv)]
    names = [n if len(n) <= 11 else n[:10] + "." for n in names]
    width = max(12, *(len(k) + 2 for k in runs))
    lines = []
    for key, unit in (("Mz", "rad"), ("mu", "rad"), ("sigma", "rad")):
        head = f"{key + ' [' + unit + ']':<{width}}" + "".join(f"{n:>12}" for n in names)
        lines += [head, "-" * len(head)]
        for name, rec in runs.items():
            row = f"{name:<{width}}" + "".join(f"{x:>12.4g}" for x in rec[key])
            if key == "Mz" and paper and rec.get("controller") in paper:
                row += "   paper " + fmt_vector(paper[rec["controller"]])
            lines.append(row)
        lines.append("")
    return "\n".join(lines[:-1])
