"""Running campaigns on Dask distributed, and replaying single runs.

:func:`run_campaign` draws every run's parameters, checks every run's configuration (so a bad
draw fails before any run starts), takes the campaign folder's lock, then sends chunks of runs as
tasks to a Dask cluster: by default an embedded :class:`distributed.LocalCluster` on this machine
(worker processes, one thread each, bound to 127.0.0.1, no dashboard unless asked), or an existing
scheduler given by its address. Each task (:func:`execute_chunk`) calls the kind's vectorised
``run_chunk``; a run that raises is stored as a failed run (its error type and message) and the
campaign goes on. The client writes each chunk to the campaign folder as soon as it completes
(:class:`flexctl.campaign.storage.CampaignStore`). Dask re-runs the tasks of a lost worker on the
others; a chunk written twice is written identically. ``resume=True`` skips the chunks already in
the folder. Losing the scheduler, or every worker, ends the call with one line within a bounded
time (:data:`SCHEDULER_TIMEOUT_S`, :data:`NO_WORKER_TIMEOUT_S`).

:func:`replay_run` re-runs one run alone, in this process, through the kind's ``run_one``, and
compares it bit for bit with the stored row (and series); a run stored as failed must raise the
same error again, which :func:`replay_run` re-raises.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import logging
import math
import os
import re
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from flexctl.campaign.kinds import Config, Kind, RunOutput, get_kind
from flexctl.campaign.sampling import RunPlan, plan_runs, run_seed
from flexctl.campaign.spec import CampaignSpec
from flexctl.campaign.storage import (
    CampaignLock,
    CampaignStore,
    config_hash,
    load_campaign_spec,
    read_chunk,
    read_manifest,
    runs_table,
    series_table,
)
from flexctl.errors import FlexctlError, ParameterError

__all__ = [
    "MAX_WORKERS_PER_CPU",
    "SCHEDULER_TIMEOUT_S",
    "NO_WORKER_TIMEOUT_S",
    "RESTART_TIMEOUT_S",
    "HEALTH_INTERVAL_S",
    "TIME_LIMIT_ERROR",
    "ChunkData",
    "CampaignRun",
    "ReplayResult",
    "execute_chunk",
    "chunk_args",
    "chunk_tables",
    "check_runs",
    "check_scheduler_address",
    "check_workers",
    "max_workers",
    "run_campaign",
    "run_serial",
    "replay_run",
    "load_campaign_spec",
]

#: ``--workers`` may be at most this many times the number of CPUs this process may use.
MAX_WORKERS_PER_CPU = 2
#: The client checks the scheduler and its workers every HEALTH_INTERVAL_S seconds.
HEALTH_INTERVAL_S = 2.0
#: A scheduler that does not answer a check within this time [s] is considered lost (Dask's own
#: TCP timeout is 30 s too; a scheduler on a loaded machine can be busy for several seconds).
SCHEDULER_TIMEOUT_S = 30.0
#: A cluster with no worker for this long [s] ends the campaign.
NO_WORKER_TIMEOUT_S = 30.0
#: ... unless a nanny of the embedded cluster is still running: it is restarting a crashed
#: worker, a new Python process that imports NumPy, SciPy and flexctl (more than 30 s on a
#: loaded machine). Then the wait is this long [s].
RESTART_TIMEOUT_S = 120.0
#: Dask's lost-worker timeout [s] while the embedded cluster lives: a year (see _restart_grace).
_NEVER_FORGET_S = 365.0 * 86400.0
#: How long [s] closing the client and the embedded cluster may take before they are abandoned.
CLOSE_TIMEOUT_S = 5.0
#: Error type stored for the runs of a chunk ended by ``campaign.chunk_time_limit_s``.
TIME_LIMIT_ERROR = "ChunkTimeLimitExceeded"
#: The watchdog of a chunk looks at the clock and the task's state this often [s].
_WATCH_POLL_S = 0.5
#: Longest error message stored per failed run (characters).
_MAX_MESSAGE = 2000


@dataclass(frozen=True)
class ChunkData:
    """What a worker sends back for one chunk: metric columns, errors and downsampled series.

    ``errors[j]`` is ``(type name, message)`` if run ``j`` failed (its metrics are then None and
    its series empty), None otherwise.
    """

    chunk: int
    run_ids: tuple[int, ...]
    metrics: dict[str, list[Any]]
    errors: tuple[tuple[str, str] | None, ...]
    t: list[NDArray[np.float64]] | None
    series: list[dict[str, NDArray[np.float64]]] | None

    @property
    def n_failed(self) -> int:
        """Number of failed runs."""
        return sum(e is not None for e in self.errors)


# -------------------------------------------------------------------------------------------------
# One chunk on a worker
# -------------------------------------------------------------------------------------------------


class _Interrupted(BaseException):
    """Raised inside a chunk's thread by its watchdog (a BaseException: kinds' handlers of
    ``Exception`` do not swallow it)."""


def _async_raise(thread_id: int, exc_type: type[BaseException] | None) -> None:
    """Raise ``exc_type`` in thread ``thread_id`` at its next bytecode (None: cancel that)."""
    arg = ctypes.py_object(exc_type) if exc_type is not None else None
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id), arg)


def _abandonment_check() -> Callable[[], bool] | None:
    """On a Dask worker: a function telling whether this task's result is still wanted."""
    try:
        from distributed import get_worker
        from distributed.worker import thread_state

        worker = get_worker()
        key = thread_state.key
    except (ImportError, ValueError, AttributeError):
        return None

    def abandoned() -> bool:
        ts = worker.state.tasks.get(key)
        return ts is None or ts.state in ("cancelled", "released", "forgotten")

    return abandoned


class _Watchdog:
    """Interrupts the calling thread when its time limit passes or its Dask task is abandoned.

    Use as ``try: with _Watchdog(...) as wd: ... except _Interrupted: wd.reason``. The thread is
    interrupted at most once, at a bytecode boundary (a single long call into compiled code is
    interrupted when it returns).
    """

    def __init__(self, time_limit_s: float | None) -> None:
        self.time_limit_s = time_limit_s
        self.reason = ""
        self._lock = threading.Lock()
        self._state = "idle"
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> _Watchdog:
        abandoned = _abandonment_check()
        if self.time_limit_s is None and abandoned is None:
            return self
        target = threading.get_ident()
        deadline = (
            None if self.time_limit_s is None else time.monotonic() + float(self.time_limit_s)
        )
        self._state = "running"

        def watch() -> None:
            while not self._stop.wait(_WATCH_POLL_S):
                reason = ""
                if deadline is not None and time.monotonic() >= deadline:
                    reason = "time"
                elif abandoned is not None and abandoned():
                    reason = "abandoned"
                if reason:
                    with self._lock:
                        if self._state == "running":
                            self._state = "fired"
                            self.reason = reason
                            _async_raise(target, _Interrupted)
                    return

        self._thread = threading.Thread(target=watch, name="flexctl-chunk-watchdog", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._thread is None:
            return
        with self._lock:
            if self._state == "fired":
                _async_raise(threading.get_ident(), None)  # if not delivered yet, cancel it
            self._state = "done"
        self._stop.set()
        self._thread.join(timeout=2.0 * _WATCH_POLL_S)


def _error(exc: BaseException) -> tuple[str, str]:
    text = str(exc)
    if len(text) > _MAX_MESSAGE:
        text = text[: _MAX_MESSAGE - 3] + "..."
    return type(exc).__name__, text


def _one(
    o: RunOutput, metrics: Sequence[str], channels: Sequence[str], every: int
) -> tuple[dict[str, Any], NDArray[np.float64] | None, dict[str, NDArray[np.float64]] | None]:
    """A run's kept metrics and downsampled series (raises if the kind returned too little)."""
    vals = {m: o.metrics[m] for m in metrics}
    if not channels:
        return vals, None, None
    if o.t is None:
        raise RuntimeError("kind returned no time series although channels were requested")
    t = np.ascontiguousarray(o.t[::every], dtype=float)
    series = {c: np.ascontiguousarray(o.series[c][::every], dtype=float) for c in channels}
    return vals, t, series


def execute_chunk(
    kind: str | Kind,
    master: int,
    chunk: int,
    run_ids: Sequence[int],
    configs: Sequence[Config],
    metrics: Sequence[str],
    channels: Sequence[str],
    every: int,
    time_limit_s: float | None = None,
) -> ChunkData:
    """Run one chunk (this is the task a Dask worker executes; pure given its arguments).

    The chunk goes through one ``run_chunk`` call. If that raises, the chunk is split in halves,
    recursively, down to single runs, so that every run that does not raise keeps its result and
    every run that raises is stored with its error (type name and message): a run's result does
    not depend on the batch it ran in (the kinds' contract). ``time_limit_s`` ends the chunk
    after that many seconds; its unfinished runs are stored as failed with the error type
    :data:`TIME_LIMIT_ERROR`. On a Dask worker the chunk also stops when its task is no longer
    wanted (its client went away).
    """
    entry = kind if isinstance(kind, Kind) else get_kind(kind)
    ids = [int(i) for i in run_ids]
    seeds = [run_seed(master, i) for i in ids]
    done: list[Any] = [None] * len(ids)

    def run_part(part: list[int]) -> None:
        try:
            outs = entry.run_chunk(
                [ids[j] for j in part], [seeds[j] for j in part], [configs[j] for j in part]
            )
            if len(outs) != len(part):
                raise RuntimeError(f"run_chunk returned {len(outs)} results for {len(part)} runs")
            results = [_one(o, metrics, channels, every) for o in outs]
        except Exception as exc:  # noqa: BLE001 - a run's failure is data, stored with the run
            if len(part) == 1:
                done[part[0]] = _error(exc)
                return
            half = len(part) // 2
            run_part(part[:half])
            run_part(part[half:])
            return
        for j, r in zip(part, results, strict=True):
            done[j] = r

    watchdog = _Watchdog(time_limit_s)
    try:
        with watchdog:
            run_part(list(range(len(ids))))
    except _Interrupted:
        if watchdog.reason == "time":
            err = (TIME_LIMIT_ERROR, f"chunk time limit of {time_limit_s:g} s exceeded")
        else:
            err = ("Abandoned", "the client no longer wants this chunk")
        done = [d if d is not None else err for d in done]

    cols: dict[str, list[Any]] = {m: [] for m in metrics}
    errors: list[tuple[str, str] | None] = []
    ts: list[NDArray[np.float64]] = []
    series: list[dict[str, NDArray[np.float64]]] = []
    empty = np.zeros(0)
    for d in done:
        if isinstance(d, tuple) and len(d) == 2 and isinstance(d[0], str):
            errors.append(d)
            for m in metrics:
                cols[m].append(None)
            ts.append(empty)
            series.append({c: empty for c in channels})
        else:
            vals, t, s = d
            errors.append(None)
            for m in metrics:
                cols[m].append(vals[m])
            if channels:
                ts.append(t)
                series.append(s)
    return ChunkData(
        chunk,
        tuple(ids),
        cols,
        tuple(errors),
        ts if channels else None,
        series if channels else None,
    )


def chunk_args(
    spec: CampaignSpec, plan: RunPlan, k: int, run_ids: Sequence[int] | None = None
) -> tuple[Any, ...]:
    """The arguments of :func:`execute_chunk` for chunk ``k`` of ``spec`` (all its runs, or
    ``run_ids``): ``execute_chunk(*chunk_args(spec, plan, k))`` runs it in this process."""
    cs = spec.chunk_size
    ids = list(range(k * cs, min((k + 1) * cs, spec.runs))) if run_ids is None else list(run_ids)
    entry = spec.kind_entry
    # a registered kind goes by name (workers look it up, the scheduler imports nothing heavy);
    # a kind defined elsewhere (a plug-in, a test) goes as the object itself
    builtin = entry.run_chunk.__module__ == Kind.__module__
    kind: str | Kind = spec.kind if builtin else entry
    return (
        kind,
        spec.seed,
        k,
        ids,
        [plan.config(i) for i in ids],
        list(spec.metrics),
        list(spec.series.channels),
        spec.series.every,
        spec.chunk_time_limit_s,
    )


def chunk_tables(
    spec: CampaignSpec, plan: RunPlan, data: ChunkData
) -> tuple[pa.Table, pa.Table | None]:
    """Arrow tables (runs, series or None) of a chunk's results."""
    ids = list(data.run_ids)
    params = plan.values[ids]
    hashes = [config_hash(spec.kind, plan.config(i)) for i in ids]
    runs = runs_table(spec, ids, params, hashes, data.metrics, data.errors)
    series = None
    if data.t is not None and data.series is not None:
        series = series_table(spec.series.channels, ids, data.t, data.series)
    return runs, series


def check_runs(spec: CampaignSpec, plan: RunPlan, run_ids: Sequence[int] | None = None) -> None:
    """Check every run's configuration; raise ParameterError naming the first bad run.

    Each distinct configuration is checked once (runs that differ only by their seed share it).
    """
    kind = spec.kind_entry
    seen: set[str] = set()
    for i in range(spec.runs) if run_ids is None else run_ids:
        cfg = plan.config(i)
        key = json.dumps(cfg, sort_keys=True)
        if key in seen:
            continue
        seen.add(key)
        try:
            kind.check_config(cfg)
        except ParameterError as exc:
            raise ParameterError(
                f"run {i}: {exc.field}", exc.value, exc.rule + " (drawn by the dispersions)"
            ) from None


# -------------------------------------------------------------------------------------------------
# The client
# -------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CampaignRun:
    """Summary of one call of :func:`run_campaign`.

    Parameters
    ----------
    directory : Path
        Campaign folder.
    runs_total : int
        Runs in the campaign.
    runs_executed : int
        Runs executed by this call (those of already finished chunks are skipped).
    runs_failed : int
        Runs of the folder stored as failed (they raised, or their chunk hit its time limit).
    elapsed_s : float
        Wall-clock time of this call [s], cluster start-up included.
    """

    directory: Path
    runs_total: int
    runs_executed: int
    runs_failed: int
    elapsed_s: float


def _cpu_count() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def max_workers() -> int:
    """Largest ``--workers``: :data:`MAX_WORKERS_PER_CPU` times the CPUs this process may use."""
    return MAX_WORKERS_PER_CPU * _cpu_count()


def check_workers(workers: Any) -> int:
    """Return ``workers`` if it is an integer in [1, :func:`max_workers`]."""
    limit = max_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= limit:
        raise ParameterError(
            "--workers",
            workers,
            f"must be an integer in [1, {limit}] ({MAX_WORKERS_PER_CPU} x the {_cpu_count()} "
            "CPUs of this machine)",
        )
    return workers


_HOST = r"(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]{0,251}[A-Za-z0-9])?)"
_ADDRESS = re.compile(rf"^(tcp|tls)://({_HOST}):([0-9]{{1,5}})$")


def check_scheduler_address(address: Any) -> str:
    """Return ``address`` if it reads ``tcp://HOST:PORT`` (or ``tls://``), 0 < PORT < 65536."""
    m = _ADDRESS.match(address) if isinstance(address, str) else None
    if m is None:
        raise ParameterError("--scheduler", address, "must look like tcp://HOST:PORT")
    if not 1 <= int(m.group(3)) <= 65535:
        raise ParameterError("--scheduler", address, "port must be in [1, 65535]")
    return address


def _dashboard_address(dashboard: Any) -> str | None:
    if dashboard is None or dashboard is False:
        return None
    port = 8787 if dashboard is True else dashboard
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ParameterError("--dashboard", dashboard, "must be a port in [0, 65535]")
    return f"127.0.0.1:{port}"


def _make_client(
    scheduler: str | None, workers: int, dashboard: str | None = None
) -> tuple[Any, Any]:
    """A client of ``scheduler``, or of a new embedded LocalCluster (no dashboard unless given).

    Dask always starts an HTTP server in the scheduler and the workers; without a dashboard their
    routes are emptied and the scheduler's binds a free loopback port, so they serve nothing.
    """
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError) as exc:
            raise ParameterError("--scheduler", scheduler, f"cannot connect ({exc})") from None
    settings: dict[str, Any] = {"distributed.worker.http.routes": []}
    if dashboard is None:
        settings["distributed.scheduler.http.routes"] = []
    with dask.config.set(settings), warnings.catch_warnings():
        # a busy dashboard port: Dask takes another one and warns; the link printed is the real one
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=dashboard if dashboard is not None else "127.0.0.1:0",
            scheduler_kwargs={"dashboard": dashboard is not None},
            worker_dashboard_address=None,
            memory_limit="2GiB",
            silence_logs=logging.CRITICAL,
        )
    return Client(cluster), cluster


def _close(client: Any, cluster: Any) -> None:
    """Close the client and the embedded cluster, giving up after :data:`CLOSE_TIMEOUT_S`."""
    with contextlib.suppress(Exception):
        client.close(timeout=CLOSE_TIMEOUT_S)
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close(timeout=CLOSE_TIMEOUT_S)


@contextlib.contextmanager
def _quiet_distributed() -> Iterator[None]:
    """Keep distributed's log records (reconnect attempts, tracebacks) off standard error.

    Dask's logging configuration gives some of its loggers their own level (``distributed.client``
    logs errors), so every ``distributed`` logger is set to CRITICAL, and restored afterwards.
    """
    import distributed  # noqa: F401 - configures its loggers first (dask's logging config)

    names = ["distributed"] + [
        n for n in logging.root.manager.loggerDict if n.startswith("distributed.")
    ]
    loggers = [logging.getLogger(n) for n in names]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


@contextlib.contextmanager
def _restart_grace() -> Iterator[None]:
    """Keep the embedded cluster from forgetting a nanny while the campaign runs.

    A LocalCluster closes and forgets a nanny if, Dask's ``distributed.deploy.lost-worker-timeout``
    (15 s) after a worker of that name left the scheduler, no worker of that name is there: a
    check at one instant, whatever happened in between. A run that crashes its worker each time
    is restarted by the nanny again and again; on a loaded machine a restart takes longer (seen
    at load 6: four crashes in a 197 s run), the check fell in a later restart, the nanny was
    gone, and the campaign ended with "no Dask worker left" instead of reporting the crashing
    chunk. No fixed grace covers a series of restarts, so the setting is :data:`_NEVER_FORGET_S`
    while the cluster lives (restored afterwards), and the campaign's own health check
    (:class:`_Health`: :data:`RESTART_TIMEOUT_S` while a nanny runs, :data:`NO_WORKER_TIMEOUT_S`
    once none does) decides when a cluster without workers is lost.
    """
    import dask

    with dask.config.set({"distributed.deploy.lost-worker-timeout": _NEVER_FORGET_S}):
        yield


class _ClusterLost(FlexctlError):
    """The scheduler or every worker was lost."""


class _Health:
    """Checks, every :data:`HEALTH_INTERVAL_S`, that the scheduler answers and has workers.

    ``restarting()`` says whether a worker may still come back by itself (a nanny of the
    embedded cluster is running); while it does, a cluster without workers is given
    :data:`RESTART_TIMEOUT_S` instead of :data:`NO_WORKER_TIMEOUT_S`. ``clock`` [s] is
    :func:`time.monotonic` (a fake clock in the tests).
    """

    def __init__(self, client: Any, where: str, *,
                 restarting: Callable[[], bool] = lambda: False,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.client = client
        self.where = where
        self.restarting = restarting
        self.clock = clock
        self.last = clock()
        self.no_worker_since: float | None = None

    def lost_scheduler(self, why: str) -> _ClusterLost:
        return _ClusterLost(
            f"lost the Dask scheduler {self.where} ({why}); the chunks written so far are kept, "
            "rerun with --resume"
        )

    def check(self, force: bool = False) -> None:
        now = self.clock()
        if not force and now - self.last < HEALTH_INTERVAL_S:
            return
        self.last = now
        if self.client.status != "running":  # "connecting" again, or given up: closed
            raise self.lost_scheduler("the connection was closed")
        try:
            workers = self.client.sync(
                self.client.scheduler.ncores_running, callback_timeout=SCHEDULER_TIMEOUT_S
            )
        except TimeoutError:
            raise self.lost_scheduler(f"no answer within {SCHEDULER_TIMEOUT_S:g} s") from None
        except Exception as exc:  # noqa: BLE001 - comm errors of several types
            raise self.lost_scheduler(type(exc).__name__) from None
        if workers:
            self.no_worker_since = None
            return
        if self.no_worker_since is None:
            self.no_worker_since = now
            return
        limit = RESTART_TIMEOUT_S if self.restarting() else NO_WORKER_TIMEOUT_S
        if now - self.no_worker_since >= limit:
            raise _ClusterLost(
                f"no Dask worker left at the scheduler {self.where} for "
                f"{limit:g} s; the chunks written so far are kept, rerun with "
                "--resume"
            )


def _nannies_running(cluster: Any) -> Callable[[], bool]:
    """Whether any nanny of ``cluster`` (an embedded LocalCluster, or None) is running."""
    if cluster is None:
        return lambda: False
    from distributed.core import Status

    def running() -> bool:
        return any(getattr(n, "status", None) == Status.running
                   for n in dict(getattr(cluster, "workers", {})).values())

    return running


def _prepare_new_folder(d: Path) -> list[Path]:
    """Create folder ``d`` and missing parents; return the folders created (outermost first)."""
    if d.exists():
        if not d.is_dir():
            raise ParameterError("--out", str(d), "is a file, not a folder")
        return []
    created = [p for p in (d, *d.parents) if not p.exists()][::-1]
    try:
        d.mkdir(parents=True)
    except OSError as exc:
        raise ParameterError("--out", str(d), f"cannot create folder ({exc.strerror})") from None
    return created


def _remove_empty(folders: Sequence[Path]) -> None:
    for p in reversed(folders):
        with contextlib.suppress(OSError):
            p.rmdir()


def run_campaign(
    spec: CampaignSpec,
    spec_text: str,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int = 2,
    resume: bool = False,
    progress: bool = True,
    dashboard: int | bool | None = None,
) -> CampaignRun:
    """Run (or resume) a campaign into folder ``out``.

    Parameters
    ----------
    spec : CampaignSpec
        The validated spec (with any ``--runs`` override applied).
    spec_text : str
        Its TOML text, stored in the folder for replay.
    out : str or Path
        Campaign folder. Its lock (``campaign.lock``) is held for the whole call: a second
        client on the same folder is refused at once.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:8786``); default: an embedded
        LocalCluster.
    workers : int
        Worker processes of the embedded cluster, 1 to :func:`max_workers` (ignored with
        ``scheduler``).
    resume : bool
        Continue the campaign already in ``out`` (same spec), skipping its finished chunks.
    progress : bool
        Show a progress bar with ETA and throughput on standard error.
    dashboard : int or True, optional
        Open the embedded cluster's Dask dashboard on 127.0.0.1 at this port (True: 8787).

    Returns
    -------
    CampaignRun

    Raises
    ------
    flexctl.errors.FlexctlError
        One line: a bad argument, a folder in use or damaged, a lost scheduler or no worker left
        (after the bounds of :data:`SCHEDULER_TIMEOUT_S` and :data:`NO_WORKER_TIMEOUT_S`), chunks
        whose tasks killed their workers, a chunk that cannot be written.
    """
    t0 = time.perf_counter()
    if scheduler is None:
        check_workers(workers)
    else:
        check_scheduler_address(scheduler)
    dash = _dashboard_address(dashboard)
    plan = plan_runs(spec)
    check_runs(spec, plan)
    d = Path(out)
    created: list[Path] = []
    if resume:
        read_manifest(d)  # a folder with no campaign is refused before anything is created
    else:
        CampaignStore.check_new(d)
        created = _prepare_new_folder(d)
    store: CampaignStore | None = None
    try:
        lock = CampaignLock.acquire(d, "--resume" if resume else "--out")
    except BaseException:
        _remove_empty(created)
        raise
    try:
        if resume:
            store = CampaignStore.resume(d, spec)
            pending = store.pending_chunks()
            done0 = store.done_runs()
        else:
            CampaignStore.check_new(d)  # again, now that the folder is ours
            pending = list(range(spec.n_chunks))
            done0 = 0
        executed = 0
        if pending:
            with _quiet_distributed(), _restart_grace():
                client, cluster = _make_client(scheduler, workers, dash)
                try:
                    if dash is not None and cluster is not None:
                        print(f"dashboard: {cluster.dashboard_link}", file=sys.stderr)
                    if store is None:
                        store = CampaignStore.create(d, spec, spec_text)
                    executed = _drive(
                        client, store, spec, plan, pending, done0, progress, scheduler
                    )
                finally:
                    _close(client, cluster)
        manifest = read_manifest(d)
        failed = sum(int(e.get("failed", 0)) for e in manifest["chunks"].values())
        return CampaignRun(d, spec.runs, executed, failed, time.perf_counter() - t0)
    finally:
        lock.release()
        if store is None:
            _remove_empty(created)


def _drive(
    client: Any,
    store: CampaignStore,
    spec: CampaignSpec,
    plan: RunPlan,
    pending: Sequence[int],
    done0: int,
    progress: bool,
    scheduler: str | None,
) -> int:
    """Submit the pending chunks, write each as it completes; return the runs executed."""
    from distributed import wait
    from distributed.scheduler import KilledWorker
    from tqdm import tqdm

    from flexctl.campaign.task import execute_chunk_task

    health = _Health(client, scheduler or "of the embedded cluster",
                     restarting=_nannies_running(None if scheduler else client.cluster))
    tag = spec.digest()[:12]
    futures: dict[Any, int] = {}

    def submit(k: int, suffix: str = "") -> Any:
        fut = client.submit(
            execute_chunk_task,
            *chunk_args(spec, plan, k),
            key=f"flexctl-campaign-{tag}-chunk-{k}{suffix}",
            retries=0,  # a run's own error is stored with it; anything else is deterministic
        )
        futures[fut] = k
        return fut

    for k in pending:
        submit(k)
    executed = 0
    killed: list[int] = []
    bar = tqdm(
        total=spec.runs,
        initial=done0,
        unit="run",
        file=sys.stderr,
        disable=not progress,
        desc=spec.name,
        smoothing=0.1,
    )

    def collect(remaining: set[Any]) -> None:
        nonlocal executed
        while remaining:
            try:
                done, _ = wait(
                    list(remaining), timeout=HEALTH_INTERVAL_S, return_when="FIRST_COMPLETED"
                )
            except TimeoutError:
                done = set()
            except Exception as exc:  # noqa: BLE001 - the client itself failed
                health.check(force=True)
                raise health.lost_scheduler(type(exc).__name__) from None
            for fut in done:
                remaining.discard(fut)
                k = futures[fut]
                if fut.status == "cancelled":
                    raise health.lost_scheduler("the connection was closed")
                if fut.status == "error":
                    task_exc = fut.exception()
                    if isinstance(task_exc, KilledWorker):
                        killed.append(k)
                        continue
                    first = str(task_exc).splitlines()[0] if str(task_exc) else ""
                    raise FlexctlError(
                        f"chunk {k}: the task failed on the worker ({type(task_exc).__name__}: "
                        f"{first}); is the same flexctl installed on every worker?"
                    ) from task_exc
                data = _finished_result(fut)
                if data is None:  # lost with its worker since wait() returned it: wait again
                    remaining.add(fut)
                    continue
                fut.release()
                runs, series = chunk_tables(spec, plan, data)
                try:
                    store.write_chunk(data.chunk, runs, series)
                except OSError as exc:
                    raise FlexctlError(
                        f"{exc.filename or store.directory}: cannot write chunk {k} "
                        f"({exc.strerror or exc})"
                    ) from exc
                executed += len(data.run_ids)
                bar.update(len(data.run_ids))
            health.check()

    try:
        collect(set(futures))
        if len(killed) > 1:
            # A worker that dies takes every task it was running with it: retry the chunks one at
            # a time, so that only those whose own runs kill a worker are reported.
            suspects, killed[:] = sorted(killed), []
            for k in suspects:
                collect({submit(k, "-alone")})
    finally:
        bar.close()
        for fut in futures:
            with contextlib.suppress(Exception):
                fut.cancel()
    if killed:
        listed = ", ".join(map(str, sorted(killed)[:10])) + (" ..." if len(killed) > 10 else "")
        raise FlexctlError(
            f"{store.directory}: chunks {listed} were not stored: each of their tasks killed "
            "the workers that ran it (a crash, or more memory than the worker's limit); the "
            "other chunks are stored, rerun with --resume to retry them"
        )
    return executed


def _finished_result(fut: Any) -> ChunkData | None:
    """The result of a future that ``wait`` returned as done, or None when it is not there.

    A finished chunk lives in its worker's memory until it is fetched: when that worker dies in
    between (another chunk killed it), the future goes back to "lost" and the scheduler computes
    it again. A plain ``fut.result()`` would then wait for that with no limit, even with no
    worker left; this waits at most :data:`HEALTH_INTERVAL_S`, so the caller goes back to
    waiting with its health checks.
    """
    if fut.status != "finished":
        return None
    try:
        result: ChunkData = fut.result(timeout=HEALTH_INTERVAL_S)
    except TimeoutError:
        return None
    return result


def run_serial(spec: CampaignSpec) -> list[RunOutput]:
    """Every run of ``spec`` in this process, one ``run_one`` call each (a baseline)."""
    plan = plan_runs(spec)
    kind = spec.kind_entry
    return [kind.run_one(run_seed(spec.seed, i), plan.config(i)) for i in range(spec.runs)]


# -------------------------------------------------------------------------------------------------
# Replay
# -------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of :func:`replay_run`.

    Parameters
    ----------
    run_id : int
        The run replayed.
    identical : bool
        True if every stored column (and series sample) equals the replay bit for bit; for a run
        stored as failed, True if the replay raised the same error (type and message).
    differences : tuple of str
        One line per differing column.
    stored, replayed : dict
        The run's row as stored and as replayed (column -> value).
    replayed_in : {"alone", "chunk"}
        ``"alone"``: the run was re-run by itself (kinds whose batch engine is batch-size
        invariant). ``"chunk"``: the kind's batch engine rounds differently with the batch size,
        so the run was re-run in its own chunk (the same batch as in the campaign) for the
        bit-for-bit check, and also alone for ``alone_max_abs_diff``.
    alone_max_abs_diff : float
        Largest absolute difference between the stored float metrics and the run re-run alone
        (0.0 when ``replayed_in == "alone"`` and identical).
    error : BaseException or None
        The exception the replay raised (for a run stored as failed; only returned, not raised,
        with ``raise_error=False``).
    """

    run_id: int
    identical: bool
    differences: tuple[str, ...]
    stored: dict[str, Any]
    replayed: dict[str, Any]
    replayed_in: str
    alone_max_abs_diff: float
    error: BaseException | None = None


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return bool(np.float64(a).view(np.int64) == np.float64(b).view(np.int64))
    return bool(a == b)


def _same_array(a: NDArray[Any], b: NDArray[Any]) -> bool:
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind == "f":
        return bool(np.array_equal(a.view(np.int64), b.view(np.int64)))
    return bool(np.array_equal(a, b))


def _replay_alone(
    spec: CampaignSpec, plan: RunPlan, run_id: int
) -> tuple[RunOutput | None, BaseException | None]:
    """Run ``run_id`` alone in this process (with the chunk time limit); (output, exception)."""
    kind = spec.kind_entry
    result: list[RunOutput] = []
    watchdog = _Watchdog(spec.chunk_time_limit_s)
    try:
        with watchdog:
            result.append(kind.run_one(run_seed(spec.seed, run_id), plan.config(run_id)))
    except _Interrupted:
        msg = f"chunk time limit of {spec.chunk_time_limit_s:g} s exceeded"
        return None, _TimeLimit(msg)
    except Exception as exc:  # noqa: BLE001 - compared with the stored error
        return None, exc
    return result[0], None


class _TimeLimit(Exception):
    """A replay ended by the chunk time limit (stored as :data:`TIME_LIMIT_ERROR`)."""


def replay_run(directory: str | Path, run_id: int, *, raise_error: bool = True) -> ReplayResult:
    """Re-run run ``run_id`` of the campaign in ``directory`` alone and compare with the stored row.

    A run stored as failed must fail again with the same error type and message; that
    exception is then re-raised (with ``raise_error=False`` it is returned in
    :attr:`ReplayResult.error` instead).

    Raises
    ------
    flexctl.errors.ParameterError
        If ``run_id`` is outside the campaign or its chunk has not been run yet.
    flexctl.campaign.storage.CorruptChunkError
        If the run's chunk file does not match the manifest or the spec.
    """
    d = Path(directory)
    spec = load_campaign_spec(d)
    if isinstance(run_id, bool) or not isinstance(run_id, int) or not 0 <= run_id < spec.runs:
        raise ParameterError("RUN_ID", run_id, f"must be an integer in [0, {spec.runs - 1}]")
    k = run_id // spec.chunk_size
    try:
        table, stored_series = read_chunk(d, spec, k)
    except KeyError:
        raise ParameterError(
            "RUN_ID", run_id, "has not been run yet (its chunk is missing)"
        ) from None
    ids = table.column("run_id").to_pylist()
    stored = {c: table.column(c)[ids.index(run_id)].as_py() for c in table.column_names}

    kind = spec.kind_entry
    plan = plan_runs(spec, run_ids=[run_id])
    if stored["error_type"] is not None:
        return _replay_failed(spec, plan, run_id, stored, raise_error)
    if kind.batch_invariant:
        out, exc = _replay_alone(spec, plan, run_id)
        if exc is not None:
            return ReplayResult(
                run_id,
                False,
                (f"error: stored none, replayed {type(exc).__name__}: {exc}",),
                stored,
                {},
                "alone",
                math.nan,
                exc,
            )
        assert out is not None
        vals, t, s = _one(out, spec.metrics, spec.series.channels, spec.series.every)
        data = ChunkData(
            k,
            (run_id,),
            {m: [vals[m]] for m in spec.metrics},
            (None,),
            None if t is None else [t],
            None if s is None else [s],
        )
        where = "alone"
    else:
        cids = list(range(k * spec.chunk_size, min((k + 1) * spec.chunk_size, spec.runs)))
        plan = plan_runs(spec, run_ids=cids)
        full = execute_chunk(*chunk_args(spec, plan, k))
        j = cids.index(run_id)
        data = ChunkData(
            k,
            (run_id,),
            {m: [v[j]] for m, v in full.metrics.items()},
            (full.errors[j],),
            None if full.t is None else [full.t[j]],
            None if full.series is None else [full.series[j]],
        )
        where = "chunk"
    runs, series = chunk_tables(spec, plan, data)
    replayed = {c: runs.column(c)[0].as_py() for c in runs.column_names}
    diffs = []
    for c in sorted(set(stored) | set(replayed)):
        if c not in stored or c not in replayed or not _same(stored[c], replayed[c]):
            diffs.append(f"{c}: stored {stored.get(c)!r}, replayed {replayed.get(c)!r}")
    if series is not None and stored_series is not None:
        st = stored_series.to_pandas()
        st = st[st["run_id"] == run_id].reset_index(drop=True)
        rt = series.to_pandas()
        for c in rt.columns:
            if c not in st.columns or not _same_array(st[c].to_numpy(), rt[c].to_numpy()):
                diffs.append(f"series {c}: differs")
    dev = 0.0
    if where == "alone":
        alone = data.metrics
    else:
        out, exc = _replay_alone(spec, plan, run_id)
        alone = {m: [None if out is None else out.metrics[m]] for m in spec.metrics}
    for m in spec.metrics:
        a, b = stored[f"m.{m}"], alone[m][0]
        if isinstance(a, float):
            dev = max(dev, abs(a - float(b))) if b is not None else math.nan
    return ReplayResult(run_id, not diffs, tuple(diffs), stored, replayed, where, dev)


def _replay_failed(
    spec: CampaignSpec, plan: RunPlan, run_id: int, stored: dict[str, Any], raise_error: bool
) -> ReplayResult:
    """Replay a run stored as failed: it must raise the same error, which is re-raised."""
    out, exc = _replay_alone(spec, plan, run_id)
    want = (stored["error_type"], stored["error"])
    if exc is not None:
        got = _error(exc)
        if isinstance(exc, _TimeLimit):
            got = (TIME_LIMIT_ERROR, str(exc))
        if got == want:
            if raise_error and not isinstance(exc, _TimeLimit):
                exc.add_note(
                    f"flexctl: run {run_id} raised this error in the campaign too (replayed alone)"
                )
                raise exc
            replayed: dict[str, Any] = {"error_type": got[0], "error": got[1]}
            return ReplayResult(run_id, True, (), stored, replayed, "alone", 0.0, exc)
        diff = f"error: stored {want[0]}: {want[1]}, replayed {got[0]}: {got[1]}"
        return ReplayResult(run_id, False, (diff,), stored, {}, "alone", math.nan, exc)
    assert out is not None
    diff = f"error: stored {want[0]}: {want[1]}, replayed: no error (the run succeeded alone)"
    done = {f"m.{m}": out.metrics[m] for m in spec.metrics}
    return ReplayResult(run_id, False, (diff,), stored, done, "alone", math.nan)
