"""What the commands share: the program's name, and the executor and worker options of
the commands that run many simulations (``sweep``, ``arena``)."""

from __future__ import annotations

import argparse
import re

from ..exceptions import ConfigError, shown
from ..studies.sweep import WORKERS_PER_CORE, cores, max_workers_limit

PROG = "dobac-pin"  # the command's name, in its messages

EXECUTORS = ("process", "dask")
# A Dask scheduler's address: SCHEME://HOST[:PORT] or HOST:PORT.
ADDRESS = re.compile(r"[A-Za-z][A-Za-z0-9+.-]*://[^\s/]+|[^\s:/]+:\d+")


def executor_kind(text: str) -> str:
    """An argparse type: --executor process, dask or a Dask scheduler's address."""
    if text in EXECUTORS or ADDRESS.fullmatch(text):
        return text
    raise argparse.ArgumentTypeError(
        f"--executor must be {' or '.join(EXECUTORS)} or a Dask scheduler's address "
        f"(tcp://HOST:PORT), got {shown(text)}"
    )


def make_executor(kind: str, workers: int | None):
    """The executor ``kind`` names and what to close after the sweep (None: our own pool)."""
    if kind == "process":
        return None, []
    try:
        import distributed
    except ImportError:
        raise ConfigError("--executor", kind, "needs Dask: pip install 'dobac-pin[dask]'") from None
    if kind == "dask":
        cluster = distributed.LocalCluster(
            n_workers=workers or None, threads_per_worker=1, dashboard_address=None
        )
        client = distributed.Client(cluster)
        return client.get_executor(), [client, cluster]
    try:
        client = distributed.Client(kind, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError("--executor", kind, f"no Dask scheduler there ({exc})") from None
    return client.get_executor(), [client]


def check_workers(args) -> None:
    """Refuse --workers beyond what this machine takes (WORKERS_PER_CORE per core)."""
    limit = max_workers_limit()
    if args.workers is not None and args.workers > limit:
        raise ConfigError(
            "--workers",
            args.workers,
            f"at most {limit} ({WORKERS_PER_CORE} per core; this machine has {cores()})",
        )
