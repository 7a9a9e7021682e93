"""Campaign folder: Parquet datasets of runs and time series, and a manifest.

Layout of a campaign folder ``DIR``::

    DIR/manifest.json             format, spec digest and canonical spec, chunks done
    DIR/spec.toml                 the spec text the campaign was started with
    DIR/runs/chunk-000000.parquet one row per run: run_id, seed_entropy, seed_spawn_key,
                                  config_hash, p.<parameter>..., m.<metric>...
    DIR/series/chunk-000000.parquet  long table: run_id, t, <channel>... (if channels are kept)

Chunk ``k`` holds runs ``k * chunk_size`` to ``(k + 1) * chunk_size - 1``. Every file is written
to a temporary name starting with ``.`` in the same folder (Parquet dataset readers skip such
names), flushed, then atomically renamed; the series file of a chunk is renamed before its runs
file, and the manifest (also written by rename) is updated after both. A chunk is complete if and
only if its runs file exists, so a half-written file is never read as complete, and writing a
chunk twice (a task retried after a worker was lost) writes the same bytes to the same name.
Load the results with :func:`load_runs` / :func:`load_series` (pandas DataFrames).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from flexctl.campaign.spec import CampaignSpec
from flexctl.errors import ParameterError

__all__ = [
    "FORMAT",
    "CampaignStore",
    "config_hash",
    "runs_table",
    "series_table",
    "load_runs",
    "load_series",
    "read_manifest",
]

FORMAT = "flexctl-campaign/1"
_MANIFEST = "manifest.json"


def config_hash(kind: str, config: Mapping[str, Any]) -> str:
    """SHA-256 (first 16 hex digits) of the kind and the resolved run configuration."""
    text = json.dumps({"kind": kind, "config": dict(config)}, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def runs_table(
    spec: CampaignSpec,
    run_ids: Sequence[int],
    params: NDArray[np.float64],
    hashes: Sequence[str],
    metrics: Mapping[str, Sequence[Any]],
) -> pa.Table:
    """Rows of a chunk: one per run, columns as in the module docstring."""
    ids = np.asarray(run_ids, dtype=np.int64)
    cols: dict[str, pa.Array] = {
        "run_id": pa.array(ids, type=pa.int64()),
        "seed_entropy": pa.array(np.full(ids.size, spec.seed, dtype=np.int64), type=pa.int64()),
        "seed_spawn_key": pa.array([json.dumps([int(i)]) for i in ids], type=pa.string()),
        "config_hash": pa.array(list(hashes), type=pa.string()),
    }
    for j, name in enumerate(spec.parameter_names):
        cols[f"p.{name}"] = pa.array(np.asarray(params[:, j], dtype=np.float64), type=pa.float64())
    kind = spec.kind_entry
    for name in spec.metrics:
        info = kind.metric(name)
        values = metrics[name]
        if info is not None and info.unit == "bool":
            cols[f"m.{name}"] = pa.array([bool(v) for v in values], type=pa.bool_())
        else:
            cols[f"m.{name}"] = pa.array(np.asarray(values, dtype=np.float64), type=pa.float64())
    return pa.table(cols)


def series_table(
    channels: Sequence[str],
    run_ids: Sequence[int],
    t: Sequence[NDArray[np.float64]],
    values: Sequence[Mapping[str, NDArray[np.float64]]],
) -> pa.Table:
    """Long table of time series: run_id, t [s] and one column per channel."""
    n = [len(ti) for ti in t]
    ids = np.repeat(np.asarray(run_ids, dtype=np.int64), n)
    cols: dict[str, pa.Array] = {
        "run_id": pa.array(ids, type=pa.int64()),
        "t": pa.array(np.concatenate(t) if t else np.zeros(0), type=pa.float64()),
    }
    for ch in channels:
        data = np.concatenate([v[ch] for v in values]) if values else np.zeros(0)
        cols[ch] = pa.array(np.asarray(data, dtype=np.float64), type=pa.float64())
    return pa.table(cols)


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _atomic_write_table(path: Path, table: pa.Table) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def read_manifest(directory: str | Path) -> dict[str, Any]:
    """Read ``DIR/manifest.json``; raise :class:`ParameterError` naming DIR if it is missing."""
    path = Path(directory) / _MANIFEST
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParameterError(
            "DIR", str(directory), "holds no campaign (no manifest.json)"
        ) from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ParameterError("DIR", str(directory), f"has an unreadable manifest ({exc})") from None
    if data.get("format") != FORMAT:
        raise ParameterError("manifest.format", data.get("format"), f"must be {FORMAT!r}")
    return dict(data)


@dataclass
class CampaignStore:
    """A campaign folder being written (only the client process writes to it).

    Use :meth:`create` for a new campaign or :meth:`resume` to continue one.
    """

    directory: Path
    spec: CampaignSpec
    manifest: dict[str, Any]

    # -- construction ---------------------------------------------------------------------------
    @staticmethod
    def check_new(directory: str | Path) -> None:
        """Raise :class:`ParameterError` if ``directory`` already holds a campaign."""
        d = Path(directory)
        if (d / _MANIFEST).exists():
            raise ParameterError(
                "--out", str(d), "already holds a campaign (use --resume to continue it)"
            )

    @classmethod
    def create(cls, directory: str | Path, spec: CampaignSpec, spec_text: str) -> CampaignStore:
        """Start a new campaign in ``directory`` (which must not already hold one)."""
        d = Path(directory)
        cls.check_new(d)
        try:
            (d / "runs").mkdir(parents=True, exist_ok=True)
            (d / "series").mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ParameterError(
                "--out", str(d), f"cannot create folder ({exc.strerror})"
            ) from None
        _atomic_write_bytes(d / "spec.toml", spec_text.encode("utf-8"))
        manifest = {
            "format": FORMAT,
            "name": spec.name,
            "kind": spec.kind,
            "spec_digest": spec.digest(),
            "spec": spec.canonical(),
            "runs": spec.runs,
            "chunk_size": spec.chunk_size,
            "n_chunks": spec.n_chunks,
            "chunks": {},
            "complete": False,
        }
        store = cls(d, spec, manifest)
        store._write_manifest()
        return store

    @classmethod
    def resume(cls, directory: str | Path, spec: CampaignSpec) -> CampaignStore:
        """Open an interrupted campaign; the spec (with its number of runs) must be the same."""
        d = Path(directory)
        manifest = read_manifest(d)
        if manifest.get("spec_digest") != spec.digest():
            raise ParameterError(
                "--resume",
                str(d),
                "the campaign there was started from a different spec or number of runs",
            )
        store = cls(d, spec, manifest)
        store._adopt_finished_files()
        return store

    # -- state ----------------------------------------------------------------------------------
    def chunk_runs(self, k: int) -> range:
        """Run ids of chunk ``k``."""
        cs = self.spec.chunk_size
        return range(k * cs, min((k + 1) * cs, self.spec.runs))

    def runs_path(self, k: int) -> Path:
        """Path of chunk ``k``'s runs file."""
        return self.directory / "runs" / f"chunk-{k:06d}.parquet"

    def series_path(self, k: int) -> Path:
        """Path of chunk ``k``'s series file."""
        return self.directory / "series" / f"chunk-{k:06d}.parquet"

    def done_chunks(self) -> set[int]:
        """Indices of the complete chunks."""
        return {int(k) for k in self.manifest["chunks"]}

    def pending_chunks(self) -> list[int]:
        """Indices of the chunks still to run, in order."""
        done = self.done_chunks()
        return [k for k in range(self.spec.n_chunks) if k not in done]

    def done_runs(self) -> int:
        """Number of runs in complete chunks."""
        return sum(len(self.chunk_runs(k)) for k in self.done_chunks())

    def _adopt_finished_files(self) -> None:
        """Count chunks whose runs file exists (renamed, hence complete) but the manifest missed."""
        changed = False
        for k in range(self.spec.n_chunks):
            if str(k) in self.manifest["chunks"]:
                if not self.runs_path(k).exists():
                    raise ParameterError(
                        "--resume", str(self.runs_path(k)), "is listed in the manifest but missing"
                    )
                continue
            path = self.runs_path(k)
            if path.exists():
                rows = pq.ParquetFile(path).metadata.num_rows
                if rows != len(self.chunk_runs(k)):
                    raise ParameterError(
                        "--resume",
                        str(path),
                        f"has {rows} rows, expected {len(self.chunk_runs(k))}",
                        show_value=False,
                    )
                self._record(k, rows)
                changed = True
        if changed:
            self._write_manifest()

    # -- writing --------------------------------------------------------------------------------
    def _record(self, k: int, rows: int) -> None:
        r = self.chunk_runs(k)
        entry: dict[str, Any] = {
            "first_run": r.start,
            "last_run": r.stop - 1,
            "rows": rows,
            "file": f"runs/{self.runs_path(k).name}",
        }
        if self.series_path(k).exists():
            entry["series_file"] = f"series/{self.series_path(k).name}"
        self.manifest["chunks"][str(k)] = entry
        self.manifest["complete"] = len(self.manifest["chunks"]) == self.spec.n_chunks

    def _write_manifest(self) -> None:
        data = json.dumps(self.manifest, indent=1, sort_keys=True, allow_nan=False)
        _atomic_write_bytes(self.directory / _MANIFEST, data.encode("utf-8"))

    def write_chunk(self, k: int, runs: pa.Table, series: pa.Table | None) -> None:
        """Write chunk ``k`` (series first, then runs, then the manifest), each atomically."""
        expected = list(self.chunk_runs(k))
        got = runs.column("run_id").to_pylist()
        if got != expected:
            raise RuntimeError(f"chunk {k}: run ids {got[:3]}... do not match {expected[:3]}...")
        if series is not None:
            _atomic_write_table(self.series_path(k), series)
        _atomic_write_table(self.runs_path(k), runs)
        self._record(k, runs.num_rows)
        self._write_manifest()


def load_runs(directory: str | Path) -> pd.DataFrame:
    """All complete runs of a campaign folder, one row per run, sorted by run id."""
    d = Path(directory)
    read_manifest(d)
    files = sorted((d / "runs").glob("chunk-*.parquet"))
    if not files:
        return pd.DataFrame({"run_id": pd.Series([], dtype="int64")})
    df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    return df.sort_values("run_id", kind="stable").reset_index(drop=True)


def load_series(directory: str | Path) -> pd.DataFrame:
    """The kept time series (long format: run_id, t, channels), sorted by run id and time."""
    d = Path(directory)
    read_manifest(d)
    done = {f.name for f in (d / "runs").glob("chunk-*.parquet")}
    files = sorted(f for f in (d / "series").glob("chunk-*.parquet") if f.name in done)
    if not files:
        return pd.DataFrame(
            {"run_id": pd.Series([], dtype="int64"), "t": pd.Series([], dtype=float)}
        )
    df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    return df.sort_values(["run_id", "t"], kind="stable").reset_index(drop=True)
