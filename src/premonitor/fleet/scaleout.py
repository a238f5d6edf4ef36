"""Splitting a fleet over workers: vehicles partitioned by id (see ``docs/fleet.md``).

Every vehicle's monitor depends only on that vehicle's measurements, the
(read-only) reach table and the obstacles, so a fleet splits into independent
partitions with no communication between them.  :func:`partition` assigns a
vehicle to a worker by a stable hash of its id (CRC-32 of the id's ``str``
modulo the number of workers): the same id always lands on the same worker, in
every process and on every machine, which is what a message-queue consumer
group keyed by vehicle id (Kafka partitions, NATS/Redis stream groups) also
guarantees.  :func:`replay_partitioned` runs one :class:`FleetMonitor` per
partition on a Dask cluster and reassembles the results in the caller's order.
"""

from __future__ import annotations

import zlib
from pathlib import Path
from typing import Hashable, Sequence

import numpy as np

from premonitor.geometry.obstacles import ObstacleSet
from premonitor.table.store import ReachTable, load_table

from premonitor.fleet.monitor import FleetConfig, FleetMonitor, FleetReplay

_TABLES: dict[str, ReachTable] = {}


def worker_of(vehicle_id: Hashable, n_workers: int) -> int:
    """Worker index of ``vehicle_id``: ``crc32(str(id)) % n_workers`` (stable across processes)."""
    if n_workers < 1:
        raise ValueError("n_workers must be >= 1")
    return zlib.crc32(str(vehicle_id).encode("utf-8")) % n_workers


def partition(vehicle_ids: Sequence[Hashable], n_workers: int) -> list[list[Hashable]]:
    """Split ``vehicle_ids`` into ``n_workers`` lists by :func:`worker_of` (input order kept within each)."""
    parts: list[list[Hashable]] = [[] for _ in range(n_workers)]
    for vid in vehicle_ids:
        parts[worker_of(vid, n_workers)].append(vid)
    return parts


def _table(table: ReachTable | str | Path) -> ReachTable:
    if isinstance(table, ReachTable):
        return table
    key = str(table)
    if key not in _TABLES:        # one verified load per worker process
        _TABLES[key] = load_table(key)
    return _TABLES[key]


def replay_partition(table: ReachTable | str | Path, obstacles: ObstacleSet, config: FleetConfig,
                     ids: Sequence[Hashable], t, x, y, vx, vy, sigma_position=None,
                     sigma_velocity=None) -> FleetReplay:
    """Replay ``(T, V_p)`` measurement arrays of one partition through its own :class:`FleetMonitor`.

    ``table`` is a :class:`~premonitor.table.ReachTable` or a path every worker
    can read (loaded and verified once per worker process).
    """
    monitor = FleetMonitor(_table(table), obstacles, config, vehicles=list(ids))
    return monitor.replay(t, x, y, vx, vy, sigma_position, sigma_velocity)


def replay_partitioned(client, table: ReachTable | str | Path, obstacles: ObstacleSet, config: FleetConfig,
                       ids: Sequence[Hashable], t, x, y, vx, vy, n_partitions: int | None = None) -> FleetReplay:
    """Replay a fleet split by :func:`partition` over the workers of a Dask ``client``.

    Parameters
    ----------
    client : dask.distributed.Client
    table : ReachTable or path
        A path is read by each worker (shared storage); a table object is
        broadcast to the workers once.
    obstacles : ObstacleSet
    config : FleetConfig
    ids : sequence of hashable
        ``V`` vehicle ids, column order of the arrays.
    t, x, y, vx, vy : array_like
        ``(T, V)`` measurements.
    n_partitions : int, optional
        Default: the number of workers.

    Returns
    -------
    FleetReplay
        Columns in the order of ``ids``; identical to one :class:`FleetMonitor`
        over all vehicles (vehicles are independent).
    """
    ids = list(ids)
    arrays = [np.asarray(a, dtype=float) for a in (t, x, y, vx, vy)]
    n = n_partitions or len(client.scheduler_info()["workers"]) or 1
    column = {vid: i for i, vid in enumerate(ids)}
    shared = client.scatter(table, broadcast=True) if isinstance(table, ReachTable) else str(table)
    futures = []
    for part in partition(ids, n):
        if not part:
            continue
        cols = np.array([column[v] for v in part], dtype=np.int64)
        futures.append(client.submit(replay_partition, shared, obstacles, config, part,
                                     *(a[:, cols] for a in arrays), pure=False))
    parts = client.gather(futures)
    return FleetReplay.concat(parts).select(ids)
