"""The campaign's cluster health check (``execution._Health``) on a fake clock and a fake client:
how long a cluster without workers is waited for, deterministically (no timed kills)."""

from __future__ import annotations

from typing import Any

import pytest

from flexctl.campaign import execution
from flexctl.campaign.execution import (
    HEALTH_INTERVAL_S,
    NO_WORKER_TIMEOUT_S,
    RESTART_TIMEOUT_S,
    _ClusterLost,
    _Health,
    _nannies_running,
)


class _Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


class _Client:
    """Answers ``ncores_running`` with the workers it is told to have."""

    status = "running"

    def __init__(self) -> None:
        self.workers: dict[str, int] = {"w0": 1}
        self.scheduler = self

    def ncores_running(self) -> dict[str, int]:
        return self.workers

    def sync(self, fn: Any, callback_timeout: float) -> Any:
        assert callback_timeout == execution.SCHEDULER_TIMEOUT_S
        return fn()


def _first_failure(restarting: bool) -> float:
    """Seconds without workers after which the check ends the campaign (checks every 0.5 s)."""
    clock, client = _Clock(), _Client()
    health = _Health(client, "here", restarting=lambda: restarting, clock=clock)
    client.workers = {}
    start = clock.t
    while clock.t - start < 1000.0:
        clock.t += 0.5
        try:
            health.check()
        except _ClusterLost as exc:
            assert "no Dask worker left at the scheduler here" in str(exc)
            return clock.t - start
    raise AssertionError("never ended")


def test_without_a_restarting_nanny_the_wait_is_the_no_worker_timeout() -> None:
    waited = _first_failure(restarting=False)
    # first seen without workers at the first check (2 s), ended at the first check >= 30 s later
    assert waited == NO_WORKER_TIMEOUT_S + HEALTH_INTERVAL_S


def test_while_a_nanny_restarts_its_worker_the_wait_is_the_restart_timeout() -> None:
    waited = _first_failure(restarting=True)
    assert RESTART_TIMEOUT_S > NO_WORKER_TIMEOUT_S
    assert waited == RESTART_TIMEOUT_S + HEALTH_INTERVAL_S


def test_a_worker_that_comes_back_resets_the_wait() -> None:
    clock, client = _Clock(), _Client()
    health = _Health(client, "here", clock=clock)
    for _ in range(5):  # four times 25 s without workers, each time a worker comes back
        client.workers = {}
        for _ in range(50):
            clock.t += 0.5
            health.check()
        client.workers = {"w1": 1}
        clock.t += HEALTH_INTERVAL_S
        health.check()
        assert health.no_worker_since is None
    client.workers = {}
    with pytest.raises(_ClusterLost):
        for _ in range(200):
            clock.t += 0.5
            health.check()


def test_checks_are_spaced_by_the_interval() -> None:
    clock, client = _Clock(), _Client()
    calls: list[float] = []
    client.ncores_running = lambda: calls.append(clock.t) or {"w": 1}  # type: ignore[method-assign]
    health = _Health(client, "here", clock=clock)
    for _ in range(40):  # 10 s in steps of 0.25 s: a check at 2, 4, 6, 8 and 10 s
        clock.t += 0.25
        health.check()
    assert calls == [1002.0, 1004.0, 1006.0, 1008.0, 1010.0]
    health.check(force=True)
    assert len(calls) == 6


def test_nannies_running_reads_the_nannies_status() -> None:
    from distributed.core import Status

    class _Nanny:
        def __init__(self, status: Status) -> None:
            self.status = status

    class _Cluster:
        workers: dict[int, _Nanny] = {}

    assert _nannies_running(None)() is False
    cluster = _Cluster()
    running = _nannies_running(cluster)
    assert running() is False
    cluster.workers = {0: _Nanny(Status.closed), 1: _Nanny(Status.closing)}
    assert running() is False
    cluster.workers[2] = _Nanny(Status.running)
    assert running() is True


class _Future:
    """A future that ``wait`` returned as done; ``lost_after_wait`` makes its worker die before
    the result is fetched (then ``result()`` blocks: here it raises, as with a timeout)."""

    def __init__(self, status: str, lost_after_wait: bool = False) -> None:
        self.status = status
        self.lost_after_wait = lost_after_wait
        self.timeouts: list[float | None] = []

    def result(self, timeout: float | None = None) -> str:
        self.timeouts.append(timeout)
        if self.lost_after_wait:
            if timeout is None:
                raise AssertionError("result() without a timeout would wait forever")
            raise TimeoutError
        return "data"


def test_a_finished_chunk_lost_before_it_is_fetched_is_waited_for_again() -> None:
    from flexctl.campaign.execution import _finished_result

    assert _finished_result(_Future("finished")) == "data"
    lost = _Future("lost")
    assert _finished_result(lost) is None and lost.timeouts == []
    assert _finished_result(_Future("pending")) is None
    racing = _Future("finished", lost_after_wait=True)
    assert _finished_result(racing) is None
    assert racing.timeouts == [HEALTH_INTERVAL_S]


def test_the_embedded_cluster_keeps_a_restarting_nanny_while_the_campaign_runs(
        faulty: Any, tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """A LocalCluster forgets a nanny whose worker is away from the scheduler Dask's
    ``distributed.deploy.lost-worker-timeout`` (15 s by default) after a worker of its name
    left: under load, restarts of a crashing worker took longer and the campaign ended with "no
    Dask worker left" (seen: the nanny gone from ``cluster.workers``, with 120 s as well: the
    check fell in a later restart). While the cluster lives the setting is a year, far beyond
    any wait of the health check; afterwards it is restored."""
    import dask
    from dask.utils import parse_timedelta

    from flexctl.campaign.spec import parse_spec_text

    key = "distributed.deploy.lost-worker-timeout"
    before = dask.config.get(key)
    seen: dict[str, Any] = {}

    class _Cluster:
        dashboard_link = ""

        def close(self, timeout: float) -> None:
            seen["closed_with"] = dask.config.get(key)

    class _Fake:
        def close(self, timeout: float) -> None:
            pass

    def make_client(scheduler: Any, workers: int, dashboard: Any) -> tuple[Any, Any]:
        seen["at_start"] = dask.config.get(key)
        return _Fake(), _Cluster()

    def drive(client: Any, *args: Any) -> int:
        seen["while_running"] = dask.config.get(key)
        return 0

    monkeypatch.setattr(execution, "_make_client", make_client)
    monkeypatch.setattr(execution, "_drive", drive)
    text = faulty.spec_text(runs=2, chunk=1)
    execution.run_campaign(parse_spec_text(text), text, tmp_path / "c", workers=1,
                           progress=False)
    for when in ("at_start", "while_running", "closed_with"):
        assert parse_timedelta(seen[when]) >= 365 * 86400, when
    assert parse_timedelta(before) < RESTART_TIMEOUT_S  # Dask's default: the case mended
    assert dask.config.get(key) == before
