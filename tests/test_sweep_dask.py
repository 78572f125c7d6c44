"""Sweeps on Dask (a fake client and cluster): in process, a cluster started or a scheduler reached,
and a scheduler that cannot be reached in one line."""

import pandas as pd
import pytest

from servo_cli.errors import SolverError
from servo_cli.record.sweeps import iter_batches


class _FakeDask:
    """dask.distributed's LocalCluster, Client and as_completed, recording how they are called
    and running each submitted batch in the test's process."""

    def __init__(self) -> None:
        self.cluster: dict[str, object] | None = None
        self.client: tuple[object, float] | None = None
        self.closed: list[str] = []
        fake = self

        class Cluster:
            def __init__(self, **options: object) -> None:
                fake.cluster = options

            def close(self) -> None:
                fake.closed.append("cluster")

        class Future:
            def __init__(self, value: pd.DataFrame) -> None:
                self.value = value

            def result(self) -> pd.DataFrame:
                return self.value

        class Client:
            def __init__(self, address: object, timeout: float) -> None:
                fake.client = (address, timeout)

            def submit(self, f, *args, pure: bool) -> Future:  # type: ignore[no-untyped-def]
                assert pure is False  # every batch is run, never taken from dask's cache
                return Future(f(*args))

            def close(self) -> None:
                fake.closed.append("client")

        self.LocalCluster, self.Client = Cluster, Client
        self.as_completed = lambda futures: list(futures)


@pytest.fixture
def fake_dask(monkeypatch: pytest.MonkeyPatch) -> _FakeDask:
    import dask.distributed

    fake = _FakeDask()
    for name in ("LocalCluster", "Client", "as_completed"):
        monkeypatch.setattr(dask.distributed, name, getattr(fake, name))

    def run_batch(plan: object, b: int) -> pd.DataFrame:
        return pd.DataFrame({"batch": [b], "plan": [id(plan)]})

    monkeypatch.setattr("servo_cli.record.sweeps.run_batch", run_batch)
    return fake


def test_iter_batches_runs_in_process_starts_the_cluster_asked_for_or_reaches_the_scheduler(
    fake_dask: _FakeDask,
) -> None:
    """No workers and no scheduler: every batch in this process, no cluster; --workers N: a
    LocalCluster of N single-threaded processes with its dashboard on a free loopback port,
    reached with the default 10 s timeout and closed after; --scheduler: that address, no
    cluster of its own (the options are those of iter_batches' docstring and the README)."""
    plan = object()
    got = [(b, rows["batch"].tolist()) for b, rows in iter_batches(plan, [3, 5])]  # type: ignore[arg-type]
    assert got == [(3, [3]), (5, [5])]
    assert fake_dask.cluster is None and fake_dask.client is None
    done = list(iter_batches(plan, [1, 2], workers=2))  # type: ignore[arg-type]
    assert [(b, rows["batch"].tolist(), rows["plan"].tolist()) for b, rows in done] == [
        (1, [1], [id(plan)]),
        (2, [2], [id(plan)]),
    ]
    assert fake_dask.cluster == {
        "n_workers": 2,
        "threads_per_worker": 1,
        "processes": True,
        "dashboard_address": "127.0.0.1:0",
    }
    assert fake_dask.client is not None and fake_dask.client[1] == 10.0
    assert fake_dask.closed == ["client", "cluster"]
    fake_dask.cluster = None
    list(iter_batches(plan, [1], scheduler="tcp://10.0.0.1:8786"))  # type: ignore[arg-type]
    assert fake_dask.cluster is None and fake_dask.client == ("tcp://10.0.0.1:8786", 10.0)


@pytest.mark.parametrize(
    ("error", "said"),
    [
        (OSError("timed out after 10 s\nTraceback ..."), "timed out after 10 s"),
        (TimeoutError(""), "TimeoutError"),
        (ValueError("  \n"), "ValueError"),
    ],
)
def test_an_unreachable_scheduler_is_one_line_naming_the_first_line_of_why(
    fake_dask: _FakeDask, monkeypatch: pytest.MonkeyPatch, error: Exception, said: str
) -> None:
    """The error's first line, or its type when it says nothing; the cluster is closed."""
    import dask.distributed

    def refuse(address: object, timeout: float) -> None:
        raise error

    monkeypatch.setattr(dask.distributed, "Client", refuse)
    with pytest.raises(SolverError) as caught:
        list(iter_batches(object(), [0], workers=2))  # type: ignore[arg-type]
    assert str(caught.value) == f"cannot reach the Dask scheduler None: {said}"
    assert fake_dask.closed == ["cluster"]
