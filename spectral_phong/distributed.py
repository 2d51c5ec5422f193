"""Renders on a Dask cluster (dask.distributed): bands of rows as tasks, the set-up sent once.

The client chooses the method and prepares the render (``pipeline.prepare_render``: the
method's tables, the Gouraud vertices), scatters it to every worker once, and submits one
task per band of rows (``pipeline.render_rows``). A bounded number of tasks is in flight, so
the client holds a few bands at a time; results are placed in order, or streamed to a Zarr
store as they arrive. Any split into bands renders each pixel with the same arithmetic, so
the image equals the single-process render bit for bit. A worker that dies mid-task has its
task run again on another (Dask's own retry); the scheduler's count of those is reported.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ._jit import set_workers
from ._jit import workers as kernel_threads
from ._types import FloatArray
from .pipeline import PreparedRender, RenderResult, chosen_method, prepare_render, render_rows, result_of
from .scene import Scene
from .schema import InputError

__all__ = ["ClusterError", "Streamed", "check_workers", "cluster", "dask_setup", "in_flight", "render_distributed", "rendered_bands",
           "retries", "start_cluster", "stream_to_zarr", "task_rows"]

_CONNECT_SECONDS = 10  # how long to wait for a --scheduler before saying it cannot be reached
_IN_FLIGHT_PER_WORKER = 2  # tasks queued per worker: it never waits for work, and few tasks are held at a time
# Local worker processes per core: more only contend for the cores, and thousands exhaust the open files allowed.
_WORKERS_PER_CORE = 4


class ClusterError(InputError):
    """A cluster that cannot be reached or was lost: reported in one line."""


@contextmanager
def cluster(workers: int | None = None, scheduler: str | None = None,
            announce: Callable[[str], None] = print) -> Iterator[Any]:
    """A ``dask.distributed.Client``: of a LocalCluster of ``workers`` processes on this machine (each
    with cores / workers kernel threads, so that they do not oversubscribe the cores), or of the
    existing cluster at ``scheduler``. ``announce`` is told the dashboard's address."""
    client, close = start_cluster(workers, scheduler, announce)
    try:
        yield client
    finally:
        close()


def start_cluster(workers: int | None = None, scheduler: str | None = None,
                  announce: Callable[[str], None] = print, fork: bool = False) -> tuple[Any, Callable[[], None]]:
    """``cluster``'s client and the call that closes it.

    ``fork`` (Linux): the LocalCluster's workers are forked from this process, inheriting what it
    has imported (import the renderer first: each worker then starts in 0.3 s instead of 1.7 s of
    colour-science and numba) and closing at once. Only for a process that has started no threads
    of its own yet (a forked child has none of them): the command line. Otherwise, and for a worker
    that Dask restarts, workers are spawned afresh.
    """
    import dask
    from dask.distributed import Client, LocalCluster

    if (workers is None) == (scheduler is None):
        raise ValueError("give workers or scheduler")
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=_CONNECT_SECONDS)
        except (OSError, TimeoutError, ValueError) as error:
            raise ClusterError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({error})") from None
        return client, client.close
    assert workers is not None
    check_workers(workers)
    method = "fork" if fork and sys.platform == "linux" else "spawn"
    with dask.config.set({"distributed.worker.multiprocessing-method": method}):
        local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                             dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
                             env={"NUMBA_NUM_THREADS": str(max(1, kernel_threads() // workers))},
                             preload=["spectral_phong.distributed"])
    client = Client(local)
    announce(f"Dask LocalCluster of {workers} worker processes; dashboard {client.dashboard_link}")

    def close() -> None:
        client.close()
        local.close()

    return client, close


def check_workers(workers: int) -> None:
    """ClusterError unless a LocalCluster of ``workers`` processes fits this machine: 1 to 4 per core."""
    cores = os.cpu_count() or 1
    if workers < 1:
        raise ClusterError(f"--workers {workers}: expected at least 1 worker process")
    if workers > _WORKERS_PER_CORE * cores:
        raise ClusterError(f"--workers {workers}: at most {_WORKERS_PER_CORE * cores} worker processes on this machine "
                           f"({_WORKERS_PER_CORE} per core, {cores} cores); for more, start a Dask cluster and give "
                           "--scheduler ADDRESS")


def dask_setup(worker: Any) -> None:
    """Run by each LocalCluster worker as it starts (Dask's preload): its share of the cores and its own handling
    of signals, both of which a forked worker would otherwise inherit from the process it was forked from."""
    set_workers(int(os.environ.get("NUMBA_NUM_THREADS") or kernel_threads()))
    # Ctrl-C reaches the whole process group: the process that started the cluster handles it and closes the
    # workers, whose SIGTERM ends them (not the command line's handler, which a forked worker inherits).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def task_rows(scene: Scene, client: Any, most_rows: int) -> int:
    """Rows per task: at least four tasks per worker (so that uneven bands balance), at most ``most_rows``."""
    workers = max(1, len(client.scheduler_info(n_workers=-1)["workers"]))
    return max(1, min(most_rows, math.ceil(scene.render.height / (4 * workers))))


def rendered_bands(prepared: PreparedRender, rows_per_band: int, client: Any = None, progress: bool = False
                   ) -> Iterator[tuple[int, FloatArray, np.ndarray, dict[str, float], float, FloatArray | None]]:
    """(first row, XYZ, spectral bands, seconds, truncation bound, standard error or None) of each band of
    ``rows_per_band`` rows of the render: in
    order in this process (``client`` None), else as the cluster's tasks finish, a bounded number in flight."""
    height = prepared.scene.render.height
    starts = list(range(0, height, rows_per_band))
    with tqdm(total=len(starts), desc="render", unit="band", disable=not progress, leave=False) as bar:
        if client is None:
            for start in starts:
                yield (start, *render_rows(prepared, start, min(start + rows_per_band, height)))
                bar.update()
            return
        from dask.distributed import as_completed

        shared = client.scatter(prepared, broadcast=True, hash=False)
        queue = iter(starts)

        def submit(start: int) -> Any:
            return client.submit(render_rows, shared, start, min(start + rows_per_band, height), pure=False,
                                 key=f"rows-{start}-{id(prepared)}")

        futures = {submit(start): start for start in _take(queue, in_flight(client))}
        running = as_completed(list(futures))
        try:
            for future in running:
                yield (futures.pop(future), *future.result())
                bar.update()
                for start in _take(queue, 1):
                    added = submit(start)
                    futures[added] = start
                    running.add(added)
        finally:
            client.cancel(list(futures))


def in_flight(client: Any) -> int:
    """How many tasks to keep queued on the cluster: a few per worker, so that none waits for work."""
    return _IN_FLIGHT_PER_WORKER * max(1, len(client.scheduler_info(n_workers=-1)["workers"]))


def _take(queue: Iterator[int], count: int) -> list[int]:
    return [start for _, start in zip(range(count), queue)]


def render_distributed(scene: Scene, client: Any, method: str | None = None, spectral: bool = True,
                       progress: bool = False) -> RenderResult:
    """``pipeline.render`` on the cluster of ``client``: the same image, bit for bit."""
    from .cube import chunk_rows

    scene, chosen, reason, choosing = chosen_method(scene, method, spectral)
    prepared = prepare_render(scene, chosen, reason, spectral)
    settings = scene.render
    bands = prepared.band_centres.size
    xyz = np.empty((settings.height, settings.width, 3))
    spectral_image = np.empty((settings.height, settings.width, bands), dtype=np.float32)
    rows = task_rows(scene, client, chunk_rows(scene, bands))
    seconds = {"tasks": 0.0, "geometry on workers": 0.0, "illumination on workers": 0.0}
    tick = time.perf_counter()
    bound = 0.0
    standard_error = np.empty_like(xyz) if prepared.illumination.estimates_error else None
    for start, band_xyz, band_spectral, spent, band_bound, band_error in rendered_bands(prepared, rows, client, progress):
        bound = max(bound, band_bound)
        xyz[start:start + band_xyz.shape[0]] = band_xyz
        spectral_image[start:start + band_xyz.shape[0]] = band_spectral
        if standard_error is not None:
            standard_error[start:start + band_xyz.shape[0]] = band_error
        seconds["geometry on workers"] += spent["geometry"]  # summed over the workers
        seconds["illumination on workers"] += spent["illumination"]
    seconds["tasks"] = time.perf_counter() - tick  # wall time: the workers' start-up, transfers and work
    return result_of(prepared, xyz, spectral_image, {"auto": choosing} | prepared.seconds | seconds, bound, standard_error)


@dataclass(frozen=True)
class Streamed:
    """What ``stream_to_zarr`` rendered: the method and why, the samples per pixel it evaluated, the rows
    per band, its stages' seconds (on the workers: summed over them) and its truncation bound
    (``RenderResult.truncation_bound``)."""

    method: str
    reason: str
    n_wavelengths: int
    rows: int
    seconds: dict[str, float]
    truncation_bound: float = 0.0


def stream_to_zarr(scene: Scene, path: str | Path, client: Any = None, progress: bool = False,
                   changes: Sequence[str] = ()) -> Streamed:
    """Render ``scene`` with its spectral image straight into the Zarr store ``path`` (cube.ZarrCube), band
    by band, in this process or on the cluster of ``client``: never whole in memory. One band is written
    (Blosc releases the GIL) while the next renders, so two are held at a time."""
    import concurrent.futures

    from .cube import chunk_rows, prepared_cube

    scene, method, reason, choosing = chosen_method(scene, None, True)
    prepared = prepare_render(scene, method, reason, True)
    rows = chunk_rows(scene, prepared.band_centres.size)
    where = " on workers" if client is not None else ""
    seconds = {"auto": choosing} | prepared.seconds | {"bands": 0.0, f"geometry{where}": 0.0, f"illumination{where}": 0.0,
                                                       "zarr writer (overlapped)": 0.0}

    def write(start: int, xyz: FloatArray, spectral: np.ndarray) -> None:
        tick = time.perf_counter()
        cube.write(start, xyz, spectral)
        seconds["zarr writer (overlapped)"] += time.perf_counter() - tick

    with prepared_cube(path, prepared, rows, changes) as cube, \
            concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="zarr writer") as writer:
        tick = time.perf_counter()
        pending, bound = None, 0.0
        for start, xyz, spectral, spent, band_bound, _ in rendered_bands(prepared, rows, client, progress):
            bound = max(bound, band_bound)
            if pending is not None:
                pending.result()
            pending = writer.submit(write, start, xyz, spectral)
            seconds[f"geometry{where}"] += spent["geometry"]
            seconds[f"illumination{where}"] += spent["illumination"]
        if pending is not None:
            pending.result()
        seconds["bands"] = time.perf_counter() - tick  # wall time of rendering and writing them
    return Streamed(method, reason, prepared.illumination.n_wavelengths, rows, seconds, bound)


def retries(client: Any, keys: Sequence[str]) -> int:
    """How often the scheduler ran the tasks ``keys`` again because a worker died while running them (their
    "suspicious" counts): ask before their futures are released, when the scheduler forgets them."""
    def count(dask_scheduler: Any, keys: Sequence[str]) -> int:
        return sum(dask_scheduler.tasks[key].suspicious for key in keys if key in dask_scheduler.tasks)

    return int(client.run_on_scheduler(count, keys=list(keys)))
