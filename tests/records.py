"""Metrics records compared across runs: everything but the wall time, which no two runs
share."""

TIMED = "tick_cost_us"


def timeless(record: dict) -> dict:
    """A metrics record without its wall time per tick (and that entry's unit)."""
    out = {k: v for k, v in record.items() if k != TIMED}
    if "units" in out:
        out["units"] = {k: v for k, v in out["units"].items() if k != TIMED}
    return out
