"""Sessions on a ``dask.distributed`` cluster (``--cluster local:N | tcp://HOST:PORT``).

No scheduler of our own: a LocalCluster (``local:N``: N worker processes, one thread each, on this
machine) or any running scheduler by address. :func:`parse_cluster` checks a spec string,
:func:`connect` opens a :class:`ClusterSession` on it. What runs there: an ingest
(:mod:`gaitdata.pipeline.cluster`) or replay's episode chunks.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from gaitdata.errors import ConfigError

__all__ = [
    "ClusterSession",
    "connect",
    "parse_cluster",
    "require_distributed",
]

_INSTALL = "install the cluster extra: pip install 'gaitdata[cluster]'"
_CONNECT_TIMEOUT_S = 20.0


# ---------------------------------------------------------------------- connecting
def parse_cluster(spec: str) -> tuple[str, int | str]:
    """``"local:N"`` -> ("local", N); ``"local"`` -> ("local", CPU count); ``"tcp://H:P"`` (or
    ``tls://``) -> ("address", spec). Anything else: :class:`ConfigError`."""
    s = spec.strip()
    if s == "local" or s.startswith("local:"):
        n_s = s.partition(":")[2] or str(os.cpu_count() or 1)
        if not n_s.isdigit() or int(n_s) < 1:
            raise ConfigError(
                f"--cluster {spec!r}: local:N needs a positive number of worker processes"
            )
        return "local", int(n_s)
    if "://" in s and s.split("://", 1)[1].rpartition(":")[2].isdigit():
        return "address", s
    raise ConfigError(
        f"--cluster {spec!r}: expected local:N (a LocalCluster of N worker processes) or a "
        "scheduler address tcp://HOST:PORT"
    )


@dataclass
class ClusterSession:
    """A connected ``distributed.Client``; ``owned``: a LocalCluster we started (closed with us)."""

    client: Any
    cluster: Any | None
    address: str
    dashboard: str | None

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info()["workers"])

    @property
    def n_threads(self) -> int:
        return int(sum(w["nthreads"] for w in self.client.scheduler_info()["workers"].values()))


def require_distributed() -> Any:
    """The ``distributed`` module, or :class:`ConfigError` saying how to install it."""
    try:
        import distributed
    except ImportError as err:  # pragma: no cover - the extra is installed with [all]
        raise ConfigError(f"--cluster needs dask.distributed; {_INSTALL}") from err
    return distributed


@contextlib.contextmanager
def _no_sigint() -> Iterator[None]:
    """Start processes that ignore SIGINT (inherited): Ctrl-C at a terminal reaches the whole
    process group, but only the coordinator should act on it (cancel, clean up, close)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def connect(cluster: str | Any, *, announce: bool = False) -> Iterator[ClusterSession]:
    """A session on ``cluster``: a spec string (:func:`parse_cluster`) or a ``distributed.Client``
    (used as is, not closed). Prints the dashboard address to stderr when ``announce`` and the
    scheduler runs one (it needs bokeh)."""
    distributed = require_distributed()
    owned_cluster = None
    if isinstance(cluster, distributed.Client):
        client, owns_client = cluster, False
    elif isinstance(cluster, str):
        kind, arg = parse_cluster(cluster)
        if kind == "local":
            import dask

            # no statistical profiler sampling the reading thread every 10 ms (we have no use
            # for it without a dashboard, and it costs CPU on small machines); the event loops'
            # tick monitor (it only logs a blocked loop) every 1 s instead of 20 ms: it halves
            # what the idle scheduler and workers burn (5 -> 2.5 % of a core on the coordinator,
            # 2.5 -> 1 % per worker, measured on 2 cores), CPU the files' work can use; the
            # system monitor (psutil: CPU, memory, network and disk counters) every 5 s instead
            # of 0.5 s and the worker's memory check every 1 s instead of 0.1 s (an idle worker
            # 9.6 -> 3.1 ms of CPU per second, the coordinator with its scheduler 15 -> 6, at
            # load ~16 on 2 cores: what a small file's ingest spent beside its work); a worker
            # over its memory limit is then stopped within 1 s. No work stealing: an ingest's
            # write task is sent to the worker holding its batch's reads (allowed elsewhere only
            # so that a lost worker's batch still completes), and a worker that stole it from a
            # busy one read the whole batch again (measured: 4 of 32 files read twice on 2
            # workers); the reads are balanced by the scheduler's placement alone
            # Workers keep glibc's own malloc trimming: the nanny's default environment sets
            # MALLOC_TRIM_THRESHOLD_=65536 (return freed memory to the system above 64 kB),
            # which also fixes glibc's mmap threshold, so every large numpy array of a read is
            # mapped, zero-filled page by page and unmapped again: a 1 M-message sqlite3
            # ingest 1.3 -> 2.1 s of CPU in a process started with it (measured, 3 paired
            # runs); the price is a worker that holds on to freed memory for reuse (its RSS
            # stays near its peak between batches)
            spawn_env = {k: v for k, v in dask.config.get(
                "distributed.nanny.pre-spawn-environ", {}).items()
                if k != "MALLOC_TRIM_THRESHOLD_"}
            settings = {"distributed.nanny.pre-spawn-environ": spawn_env,
                        "distributed.worker.profile.enabled": False,
                        "distributed.scheduler.work-stealing": False,
                        "distributed.admin.tick.interval": "1s",
                        "distributed.admin.system-monitor.interval": "5s",
                        "distributed.worker.memory.monitor-interval": "1s"}
            with dask.config.set(settings), _no_sigint():
                owned_cluster = distributed.LocalCluster(
                    n_workers=int(arg),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",
                    silence_logs=logging.CRITICAL,  # no shutdown noise on the terminal
                )
            client = distributed.Client(owned_cluster)
        else:
            try:
                client = distributed.Client(str(arg), timeout=f"{_CONNECT_TIMEOUT_S}s")
            except (OSError, TimeoutError) as err:
                raise ConfigError(
                    f"--cluster {arg}: cannot reach a dask scheduler there ({err}); start one "
                    "with `dask scheduler` and workers with `dask worker ADDRESS`, or use local:N"
                ) from err
        owns_client = True
    else:
        raise ConfigError(
            f"cluster: expected 'local:N', 'tcp://HOST:PORT' or a distributed.Client, got "
            f"{type(cluster).__name__}"
        )
    try:
        try:
            client.wait_for_workers(1, timeout=_CONNECT_TIMEOUT_S)
        except TimeoutError as err:
            raise ConfigError(
                f"--cluster {client.scheduler.address}: no worker joined the scheduler within "
                f"{_CONNECT_TIMEOUT_S:.0f} s; start workers with `dask worker ADDRESS`"
            ) from err
        services = client.scheduler_info().get("services", {})
        dashboard = client.dashboard_link if "dashboard" in services else None
        session = ClusterSession(client, owned_cluster, client.scheduler.address, dashboard)
        if announce:
            where = f", dashboard {dashboard}" if dashboard else ""
            print(
                f"dask cluster {session.address}: {session.n_workers} worker(s), "
                f"{session.n_threads} thread(s){where}",
                file=sys.stderr,
            )
        yield session
    finally:
        if owns_client:
            with contextlib.suppress(Exception):
                client.close()
        if owned_cluster is not None:
            with contextlib.suppress(Exception):
                owned_cluster.close()

