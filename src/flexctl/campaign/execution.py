"""Running campaigns on Dask distributed, and replaying single runs.

:func:`run_campaign` draws every run's parameters, checks every run's configuration (so a bad
draw fails before any run starts), then sends chunks of runs as tasks to a Dask cluster: by
default an embedded :class:`distributed.LocalCluster` on this machine (worker processes, one
thread each, bound to 127.0.0.1), or an existing scheduler given by its address. Each task calls
the kind's vectorised ``run_chunk``; the client writes each chunk to the campaign folder as soon
as it completes (:class:`flexctl.campaign.storage.CampaignStore`). Dask re-runs the tasks of a
lost worker on the others; a chunk written twice is written identically. ``resume=True`` skips
the chunks already in the folder.

:func:`replay_run` re-runs one run alone, in this process, through the kind's ``run_one``, and
compares it bit for bit with the stored row (and series).
"""

from __future__ import annotations

import json
import logging
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from flexctl.campaign.kinds import Config, RunOutput, get_kind
from flexctl.campaign.sampling import RunPlan, plan_runs, run_seed
from flexctl.campaign.spec import CampaignSpec, parse_spec_text
from flexctl.campaign.storage import (
    CampaignStore,
    config_hash,
    read_manifest,
    runs_table,
    series_table,
)
from flexctl.errors import FlexctlError, ParameterError

__all__ = [
    "ChunkData",
    "CampaignRun",
    "ReplayResult",
    "execute_chunk",
    "chunk_tables",
    "check_runs",
    "run_campaign",
    "run_serial",
    "replay_run",
    "load_campaign_spec",
]


@dataclass(frozen=True)
class ChunkData:
    """What a worker sends back for one chunk: metric columns and downsampled series."""

    chunk: int
    run_ids: tuple[int, ...]
    metrics: dict[str, list[Any]]
    t: list[NDArray[np.float64]] | None
    series: list[dict[str, NDArray[np.float64]]] | None


def _collect(
    chunk: int,
    run_ids: Sequence[int],
    outs: Sequence[RunOutput],
    metrics: Sequence[str],
    channels: Sequence[str],
    every: int,
) -> ChunkData:
    cols: dict[str, list[Any]] = {m: [] for m in metrics}
    for o in outs:
        for m in metrics:
            cols[m].append(o.metrics[m])
    if not channels:
        return ChunkData(chunk, tuple(int(i) for i in run_ids), cols, None, None)
    ts = []
    series = []
    for o in outs:
        if o.t is None:
            raise RuntimeError("kind returned no time series although channels were requested")
        ts.append(np.ascontiguousarray(o.t[::every], dtype=float))
        series.append(
            {c: np.ascontiguousarray(o.series[c][::every], dtype=float) for c in channels}
        )
    return ChunkData(chunk, tuple(int(i) for i in run_ids), cols, ts, series)


def execute_chunk(
    kind_name: str,
    master: int,
    chunk: int,
    run_ids: Sequence[int],
    configs: Sequence[Config],
    metrics: Sequence[str],
    channels: Sequence[str],
    every: int,
) -> ChunkData:
    """Run one chunk (this is the task a Dask worker executes; pure given its arguments)."""
    kind = get_kind(kind_name)
    seeds = [run_seed(master, i) for i in run_ids]
    outs = kind.run_chunk(list(run_ids), seeds, list(configs))
    return _collect(chunk, run_ids, outs, metrics, channels, every)


def chunk_tables(
    spec: CampaignSpec, plan: RunPlan, data: ChunkData
) -> tuple[pa.Table, pa.Table | None]:
    """Arrow tables (runs, series or None) of a chunk's results."""
    ids = list(data.run_ids)
    params = plan.values[ids]
    hashes = [config_hash(spec.kind, plan.config(i)) for i in ids]
    runs = runs_table(spec, ids, params, hashes, data.metrics)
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
    elapsed_s : float
        Wall-clock time of this call [s], cluster start-up included.
    """

    directory: Path
    runs_total: int
    runs_executed: int
    elapsed_s: float


def _make_client(scheduler: str | None, workers: int) -> tuple[Any, Any]:
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError) as exc:
            raise ParameterError("--scheduler", scheduler, f"cannot connect ({exc})") from None
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        memory_limit="2GiB",
        silence_logs=logging.CRITICAL,
    )
    return Client(cluster), cluster


def run_campaign(
    spec: CampaignSpec,
    spec_text: str,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int = 2,
    resume: bool = False,
    progress: bool = True,
) -> CampaignRun:
    """Run (or resume) a campaign into folder ``out``.

    Parameters
    ----------
    spec : CampaignSpec
        The validated spec (with any ``--runs`` override applied).
    spec_text : str
        Its TOML text, stored in the folder for replay.
    out : str or Path
        Campaign folder.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:8786``); default: an embedded
        LocalCluster.
    workers : int
        Worker processes of the embedded cluster (ignored with ``scheduler``).
    resume : bool
        Continue the campaign already in ``out`` (same spec), skipping its finished chunks.
    progress : bool
        Show a progress bar with ETA and throughput on standard error.

    Returns
    -------
    CampaignRun
    """
    t0 = time.perf_counter()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("--workers", workers, "must be an integer >= 1")
    plan = plan_runs(spec)
    check_runs(spec, plan)
    store: CampaignStore | None = None
    if resume:
        store = CampaignStore.resume(out, spec)
        pending = store.pending_chunks()
        done0 = store.done_runs()
    else:
        CampaignStore.check_new(out)
        pending = list(range(spec.n_chunks))
        done0 = 0
    executed = 0
    if not pending:
        return CampaignRun(Path(out), spec.runs, 0, time.perf_counter() - t0)
    from distributed import as_completed
    from tqdm import tqdm

    # connect (or start the embedded cluster) before creating the folder, so that a scheduler
    # that cannot be reached leaves nothing behind
    client, cluster = _make_client(scheduler, workers)
    try:
        if store is None:
            store = CampaignStore.create(out, spec, spec_text)
        bar = tqdm(
            total=spec.runs,
            initial=done0,
            unit="run",
            file=sys.stderr,
            disable=not progress,
            desc=spec.name,
            smoothing=0.1,
        )
        try:
            futures = []
            tag = spec.digest()[:12]
            for k in pending:
                ids = list(store.chunk_runs(k))
                futures.append(
                    client.submit(
                        execute_chunk,
                        spec.kind,
                        spec.seed,
                        k,
                        ids,
                        [plan.config(i) for i in ids],
                        list(spec.metrics),
                        list(spec.series.channels),
                        spec.series.every,
                        key=f"flexctl-campaign-{tag}-chunk-{k}",
                        retries=3,
                    )
                )
            for fut in as_completed(futures):
                data: ChunkData = fut.result()
                runs, series = chunk_tables(spec, plan, data)
                store.write_chunk(data.chunk, runs, series)
                executed += len(data.run_ids)
                bar.update(len(data.run_ids))
                fut.release()
        finally:
            bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return CampaignRun(Path(out), spec.runs, executed, time.perf_counter() - t0)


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
        True if every stored column (and series sample) equals the replay bit for bit.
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
    """

    run_id: int
    identical: bool
    differences: tuple[str, ...]
    stored: dict[str, Any]
    replayed: dict[str, Any]
    replayed_in: str
    alone_max_abs_diff: float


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


def load_campaign_spec(directory: str | Path) -> CampaignSpec:
    """The spec a campaign folder was run with (its spec.toml with the manifest's run count)."""
    d = Path(directory)
    manifest = read_manifest(d)
    try:
        text = (d / "spec.toml").read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError("DIR", str(d), f"has no readable spec.toml ({exc.strerror})") from None
    spec = parse_spec_text(text, source=str(d / "spec.toml")).with_runs(int(manifest["runs"]))
    if spec.digest() != manifest["spec_digest"]:
        raise FlexctlError(f"{d}: spec.toml does not match the manifest's spec digest")
    return spec


def replay_run(directory: str | Path, run_id: int) -> ReplayResult:
    """Re-run run ``run_id`` of the campaign in ``directory`` alone and compare with the stored row.

    Raises
    ------
    flexctl.errors.ParameterError
        If ``run_id`` is outside the campaign or its chunk has not been run yet.
    """
    d = Path(directory)
    spec = load_campaign_spec(d)
    if isinstance(run_id, bool) or not isinstance(run_id, int) or not 0 <= run_id < spec.runs:
        raise ParameterError("RUN_ID", run_id, f"must be an integer in [0, {spec.runs - 1}]")
    k = run_id // spec.chunk_size
    path = d / "runs" / f"chunk-{k:06d}.parquet"
    if not path.exists():
        raise ParameterError("RUN_ID", run_id, "has not been run yet (its chunk is missing)")
    table = pq.read_table(path)
    ids = table.column("run_id").to_pylist()
    stored = {c: table.column(c)[ids.index(run_id)].as_py() for c in table.column_names}

    kind = spec.kind_entry
    if kind.batch_invariant:
        plan = plan_runs(spec, run_ids=[run_id])
        out = kind.run_one(run_seed(spec.seed, run_id), plan.config(run_id))
        data = _collect(k, [run_id], [out], spec.metrics, spec.series.channels, spec.series.every)
        where = "alone"
    else:
        ids = list(range(k * spec.chunk_size, min((k + 1) * spec.chunk_size, spec.runs)))
        plan = plan_runs(spec, run_ids=ids)
        full = execute_chunk(
            spec.kind,
            spec.seed,
            k,
            ids,
            [plan.config(i) for i in ids],
            spec.metrics,
            spec.series.channels,
            spec.series.every,
        )
        j = ids.index(run_id)
        data = ChunkData(
            k,
            (run_id,),
            {m: [v[j]] for m, v in full.metrics.items()},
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
    if series is not None:
        spath = d / "series" / f"chunk-{k:06d}.parquet"
        st = pq.read_table(spath).to_pandas()
        st = st[st["run_id"] == run_id].reset_index(drop=True)
        rt = series.to_pandas()
        for c in rt.columns:
            if c not in st.columns or not _same_array(st[c].to_numpy(), rt[c].to_numpy()):
                diffs.append(f"series {c}: differs")
    if where == "alone":
        alone = data.metrics
    else:
        out = kind.run_one(run_seed(spec.seed, run_id), plan.config(run_id))
        alone = {m: [out.metrics[m]] for m in spec.metrics}
    dev = 0.0
    for m in spec.metrics:
        a, b = stored[f"m.{m}"], alone[m][0]
        if isinstance(a, float):
            dev = max(dev, abs(a - float(b)))
    return ReplayResult(run_id, not diffs, tuple(diffs), stored, replayed, where, dev)
