"""Campaign folder: atomic chunk files, manifest, resume bookkeeping."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from flexctl.campaign.execution import chunk_tables, execute_chunk
from flexctl.campaign.sampling import plan_runs
from flexctl.campaign.spec import parse_spec_text
from flexctl.campaign.storage import CampaignStore, config_hash, load_runs, read_manifest
from flexctl.errors import ParameterError


def _chunk(spec, k):  # type: ignore[no-untyped-def]
    plan = plan_runs(spec)
    ids = list(range(k * spec.chunk_size, min((k + 1) * spec.chunk_size, spec.runs)))
    data = execute_chunk(
        spec.kind, spec.seed, k, ids, [plan.config(i) for i in ids], list(spec.metrics), [], 1
    )
    return chunk_tables(spec, plan, data)


def test_chunk_written_twice_is_byte_identical(tmp_path: Path, make_spec: Callable) -> None:
    text = make_spec()
    spec = parse_spec_text(text)
    store = CampaignStore.create(tmp_path / "c", spec, text)
    runs, series = _chunk(spec, 1)
    store.write_chunk(1, runs, series)
    first = store.runs_path(1).read_bytes()
    store.write_chunk(1, *_chunk(spec, 1))
    assert store.runs_path(1).read_bytes() == first
    assert list(read_manifest(tmp_path / "c")["chunks"]) == ["1"]
    assert store.pending_chunks() == [0, 2, 3, 4]


def test_temp_files_are_never_read_as_results(tmp_path: Path, make_spec: Callable) -> None:
    text = make_spec()
    spec = parse_spec_text(text)
    store = CampaignStore.create(tmp_path / "c", spec, text)
    store.write_chunk(0, *_chunk(spec, 0))
    # a half-written temp file left by a killed writer
    (tmp_path / "c" / "runs" / ".chunk-000001.parquet.999.tmp").write_bytes(b"PAR1 garbage")
    df = load_runs(tmp_path / "c")
    assert df["run_id"].tolist() == [0, 1, 2, 3, 4]
    # pyarrow's own dataset reader skips dot files as well
    assert len(pd.read_parquet(tmp_path / "c" / "runs")) == 5
    resumed = CampaignStore.resume(tmp_path / "c", spec)
    assert resumed.pending_chunks() == [1, 2, 3, 4]


def test_resume_adopts_a_renamed_chunk_the_manifest_missed(
    tmp_path: Path, make_spec: Callable
) -> None:
    text = make_spec()
    spec = parse_spec_text(text)
    store = CampaignStore.create(tmp_path / "c", spec, text)
    store.write_chunk(0, *_chunk(spec, 0))
    manifest_before = (tmp_path / "c" / "manifest.json").read_bytes()
    store.write_chunk(3, *_chunk(spec, 3))
    # simulate a kill between the rename of chunk 3 and the manifest update
    (tmp_path / "c" / "manifest.json").write_bytes(manifest_before)
    resumed = CampaignStore.resume(tmp_path / "c", spec)
    assert resumed.pending_chunks() == [1, 2, 4]
    assert set(json.loads((tmp_path / "c" / "manifest.json").read_text())["chunks"]) == {"0", "3"}


def test_resume_rejects_missing_listed_chunk(tmp_path: Path, make_spec: Callable) -> None:
    text = make_spec()
    spec = parse_spec_text(text)
    store = CampaignStore.create(tmp_path / "c", spec, text)
    store.write_chunk(2, *_chunk(spec, 2))
    store.runs_path(2).unlink()
    with pytest.raises(ParameterError, match="missing"):
        CampaignStore.resume(tmp_path / "c", spec)


def test_row_contents(tmp_path: Path, make_spec: Callable) -> None:
    spec = parse_spec_text(make_spec())
    runs, _ = _chunk(spec, 4)
    df = runs.to_pandas()
    assert df["run_id"].tolist() == [20, 21, 22, 23]
    plan = plan_runs(spec)
    assert df["config_hash"].tolist() == [
        config_hash(spec.kind, plan.config(i)) for i in range(20, 24)
    ]
    assert len(set(df["config_hash"])) == 4
    assert [c for c in df.columns if c.startswith("p.")] == ["p.K2", "p.I_G", "p.M"]


def test_not_a_campaign_folder(tmp_path: Path) -> None:
    with pytest.raises(ParameterError) as info:
        load_runs(tmp_path)
    assert info.value.field == "DIR"


def test_copied_folder_loads_identically(tmp_path: Path, embedded_run: Path) -> None:
    shutil.copytree(embedded_run, tmp_path / "copy")
    pd.testing.assert_frame_equal(load_runs(embedded_run), load_runs(tmp_path / "copy"))
    assert pq.ParquetFile(embedded_run / "runs" / "chunk-000000.parquet").metadata.num_rows == 5
