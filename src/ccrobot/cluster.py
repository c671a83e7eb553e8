"""The Dask cluster that parallel studies run on (``ccrobot sweep``, multi-start
identification): an existing scheduler, or a LocalCluster of single-threaded worker processes
(each keeps its compiled solvers). ``distributed`` is imported only when a cluster is opened.

>>> from ccrobot.cluster import chunks
>>> chunks(list(range(5)), 1, per_worker=2)
[[0, 1, 2], [3, 4]]
"""

from __future__ import annotations

from contextlib import contextmanager

from ccrobot.extras import require

__all__ = ["chunks", "dask_client", "open_client"]


def open_client(scheduler: str | None, workers: int):
    """(client, cluster): a ``distributed.Client`` of the scheduler at ``scheduler``
    (``tcp://host:port``; cluster None), else of a new LocalCluster of ``workers`` processes,
    one thread each (close both when done; :func:`dask_client` does). Without the ``cluster``
    extra: :class:`ccrobot.extras.MissingExtraError`."""
    require("distributed", "cluster", "a Dask cluster (sweeps, multi-start identification)")
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout=30), None
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=40,
    )
    return Client(cluster, timeout=30), cluster


@contextmanager
def dask_client(client=None, scheduler: str | None = None, workers: int = 2):
    """``client`` as it is (not closed), else one from :func:`open_client`, closed after."""
    if client is not None:
        yield client
        return
    client, cluster = open_client(scheduler, workers)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def chunks(items: list, n_workers: int, per_worker: int = 8) -> list[list]:
    """``items`` cut into about ``per_worker`` chunks per worker (at least one item each):
    a few items per task keep the scheduler's per-task cost small against the work."""
    size = max(1, -(-len(items) // max(1, n_workers * per_worker)))
    return [items[i : i + size] for i in range(0, len(items), size)]
