"""Where the runs of a sweep or a tuning study execute: serially, or on Dask distributed.

* ``workers=0``: in this process, one run after the other (debugging, reference results);
* ``workers=N`` (default: the number of cores): an embedded ``LocalCluster`` of N worker
  processes with one thread each, on loopback, without a dashboard, and without the
  dashboard's bookkeeping in the workers (:data:`LOCAL_CLUSTER_CONFIG`);
* ``scheduler='tcp://host:8786'``: an existing Dask cluster whose workers have this
  workspace installed (``source env.sh`` before ``dask worker``).

:meth:`Engine.run_unordered` yields results as they complete, so a caller can store each at
once; a task that dies with its worker comes back as the exception, not as a lost sweep.
Dask's nanny starts workers with ``OMP_NUM_THREADS=MKL_NUM_THREADS=OPENBLAS_NUM_THREADS=1``
(``distributed.nanny.pre-spawn-environ``); the serial engine sets the same variables for
the libraries loaded after it, so numerical libraries run single-threaded everywhere.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
import os
import sys
import time
from typing import Any, TextIO, TYPE_CHECKING

if TYPE_CHECKING:
    from dask.distributed import Client, LocalCluster

__all__ = ['Engine', 'Progress', 'default_workers', 'LOCAL_CLUSTER_CONFIG']

#: Dask settings of the embedded LocalCluster (its nannies hand them to the worker
#: processes). With no dashboard served, nobody reads the workers' statistical profile, a
#: thread that takes the GIL every 10 ms to walk the running task's stack; the event loops'
#: 20 ms blocking check and 0.5 s system monitor wake each process, scheduler included,
#: in the middle of the runs as well (docs/DESIGN.md, Sweeps; ``make bench`` times the
#: engine against Dask's own settings). An existing cluster (``scheduler=``) keeps its own.
LOCAL_CLUSTER_CONFIG = {'distributed.worker.profile.enabled': False,
                        'distributed.admin.tick.interval': '500ms',
                        'distributed.admin.system-monitor.interval': '2s'}


def default_workers() -> int:
    """One worker per core."""
    return os.cpu_count() or 1


class Engine:
    """Runs ``fn(item, *args)`` for many items; a context manager (closes the cluster).

    Parameters
    ----------
    workers : int, optional
        0: serial in this process; N > 0: embedded LocalCluster of N processes (default:
        one per core). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``).
    cluster_config : mapping, optional
        Dask settings of the embedded LocalCluster (default :data:`LOCAL_CLUSTER_CONFIG`;
        ``{}``: Dask's own, the baseline of ``make bench``).
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 cluster_config: Mapping[str, Any] | None = None) -> None:
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 0:
            raise ValueError(f'workers: expected >= 0, got {workers}')
        self.scheduler = scheduler or None
        self.cluster_config = dict(LOCAL_CLUSTER_CONFIG if cluster_config is None
                                   else cluster_config)
        self.client: Client | None = None
        self.cluster: LocalCluster | None = None

    @property
    def label(self) -> str:
        """What runs the tasks, for messages."""
        if self.scheduler:
            n = self.n_workers if self.client else '?'
            return f'Dask cluster at {self.scheduler} ({n} workers)'
        if self.workers == 0:
            return 'serial (this process)'
        return f'Dask LocalCluster, {self.workers} worker process(es) x 1 thread'

    @property
    def n_workers(self) -> int:
        """Processes that run tasks at once (1 when serial)."""
        if self.client is not None:
            return max(1, len(self.client.scheduler_info()['workers']))
        return max(1, self.workers)

    def __enter__(self) -> Engine:
        if self.scheduler is None and self.workers == 0:
            for var in ('OMP_NUM_THREADS', 'MKL_NUM_THREADS', 'OPENBLAS_NUM_THREADS'):
                os.environ.setdefault(var, '1')
            return self
        import dask
        from dask.distributed import Client, LocalCluster

        if self.scheduler:
            self.client = Client(self.scheduler, timeout='30s')
        else:
            with dask.config.set(self.cluster_config):
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                            processes=True, host='127.0.0.1',
                                            dashboard_address=None, silence_logs=40)
            self.client = Client(self.cluster)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the client and (when embedded) the cluster."""
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def run_unordered(self, fn: Callable[..., Any], items: Iterable[Any],
                      keys: Iterable[str], *args: Any) -> Iterator[tuple[Any, Any, bool]]:
        """Yield ``(item, result, ok)`` as runs complete (``ok`` False: result = exception).

        ``keys`` name the tasks on the cluster (unique per item).
        """
        items = list(items)
        if self.client is None:
            for item in items:
                try:
                    yield item, fn(item, *args), True
                except Exception as exc:  # noqa: BLE001 (reported per item)
                    yield item, exc, False
            return
        from dask.distributed import as_completed

        futures = {}
        for item, key in zip(items, keys, strict=True):
            futures[self.client.submit(fn, item, *args, key=key, pure=False)] = item
        try:
            for future in as_completed(futures):
                item = futures[future]
                try:
                    yield item, future.result(), True
                except Exception as exc:  # noqa: BLE001 (a worker died, a task raised)
                    yield item, exc, False
                future.release()
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                self.client.cancel(pending)


class Progress:
    """One-line progress on stderr: done / failed / total, elapsed, estimated time left.

    Redrawn in place on a terminal; otherwise a line every ``every`` results.
    """

    def __init__(self, total: int, label: str = 'sweep', every: int | None = None,
                 stream: TextIO | None = None) -> None:
        self.total, self.label = total, label
        self.done = self.failed = 0
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.every = every or max(1, total // 20)
        self.t0 = time.monotonic()

    def line(self) -> str:
        """The current progress line."""
        n = self.done + self.failed
        elapsed = time.monotonic() - self.t0
        eta = elapsed / n * (self.total - n) if n else float('nan')
        bar = '#' * int(30 * n / max(self.total, 1))
        eta_text = '?' if eta != eta else _clock(eta)
        return (f'{self.label} [{bar:<30}] {n}/{self.total} done ({self.failed} failed), '
                f'{_clock(elapsed)} elapsed, ETA {eta_text}')

    def update(self, failed: bool) -> None:
        """Count one finished run."""
        if failed:
            self.failed += 1
        else:
            self.done += 1
        n = self.done + self.failed
        if self.tty:
            print('\r' + self.line(), end='\n' if n >= self.total else '', file=self.stream,
                  flush=True)
        elif n % self.every == 0 or n >= self.total:
            print(self.line(), file=self.stream, flush=True)


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f'{h}:{m:02d}:{s:02d}' if h else f'{m}:{s:02d}'
