"""Where the cells of a sweep or a study run (``camsim.engine``): in this process (``--serial``), on an embedded
Dask ``LocalCluster`` (the default; one worker process per usable core, one render at a time in each, Dr.Jit's
thread pool split between them), or on an existing Dask cluster (``--scheduler tcp://HOST:8786``: ``dask
scheduler`` / ``dask worker``, Kubernetes, SLURM through dask-jobqueue).

Each task is ``run_task``: it initialises its worker process once (``init_worker``: the Mitsuba variant, Dr.Jit's
thread count and camsim's camera plugin, which a fresh process does not have), runs the cell's function (a
sweep cell's ``camsim run``, a study's group of settings) and *returns the files* (relative path -> bytes) with
the cell's timings and render counts. The client alone writes them: into the resume journal as each cell
arrives, and into ``--out`` through the staging folder at the end. Returning results instead of letting workers
write a shared folder keeps the output rules of one run for the whole sweep (nothing half-written, nothing
outside ``--out``, an output that appears at once), needs no file system shared with the workers (a cloud
cluster has none), and makes a worker that dies mid-cell harmless: it wrote nothing the client uses, and Dask
runs the cell again on another worker (the scheduler's ``allowed-failures``). A cell is a pure function of its
config, so where and how often it ran changes no byte of the results.

Workers keep their renders in the client's render cache folder (``--cache`` or the default), at the same path on
their own machine (on a shared file system it is one cache for all). Files a config names (a scene file, a
sensitivity CSV) must be readable at the same path on the workers.
"""
from __future__ import annotations

import contextlib
import logging
import os
import socket
import tempfile
import time
from pathlib import Path

_INIT: dict = {}


def init_worker(threads: int | None = None, variant: str = "auto") -> None:
    """Select the Mitsuba variant, set Dr.Jit's thread count and register camsim's camera plugin in this process
    (idempotent: once per worker process)."""
    if _INIT.get("variant") == variant and _INIT.get("threads") == threads:
        return
    from camsim.renderer import variant as variants

    _INIT["selected"] = variants.select(variant).variant()
    if threads:
        import drjit as dr

        dr.set_thread_count(int(threads))
    from camsim.renderer import camera

    camera.register()
    _INIT.update(variant=variant, threads=threads)


class _Collect(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.lines: list[str] = []

    def emit(self, record):
        self.lines.append(record.getMessage())


def scratch_folder(task: dict) -> Path:
    """A fresh folder for one cell's work (removed by the caller): under the client's scratch folder where this
    process sees it (same machine), else the Dask worker's local directory, else the system's temporary
    folder."""
    wanted = task.get("scratch")
    if wanted and Path(wanted).parent.is_dir():
        Path(wanted).mkdir(exist_ok=True)
        where = Path(wanted)
    else:
        where = Path(tempfile.gettempdir())
        with contextlib.suppress(Exception):
            from distributed import get_worker

            where = Path(get_worker().local_directory)
    return Path(tempfile.mkdtemp(prefix=f"{task['name']}-", dir=where))


def render_store(task: dict):
    """The render cache a task names (``cache``, ``cache_max_bytes``), None for none."""
    from . import cache

    return cache.RenderStore(task["cache"], task.get("cache_max_bytes")) if task.get("cache") else None


def run_task(task: dict) -> dict:
    """Run one cell: ``task["fn"]`` ("module:function", e.g. ``camsim.sweep:run_cell``) called with the task,
    returning its ``files`` (relative path -> bytes), ``renders`` (hits, misses) and ``timings``; here it gains
    the seconds it took, where it ran and the warnings it logged."""
    import importlib

    init_worker(task.get("threads"), task.get("variant", "auto"))
    from .log import logger

    module, _, name = task["fn"].partition(":")
    fn = getattr(importlib.import_module(module), name)
    handler, propagate, others = _Collect(), logger.propagate, list(logger.handlers)
    for h in others:  # the cell's warnings go back to the client with its results (the command prints them)
        logger.removeHandler(h)
    logger.addHandler(handler)
    logger.propagate = False
    t0 = time.perf_counter()
    try:
        result = fn(task)
    finally:
        logger.removeHandler(handler)
        for h in others:
            logger.addHandler(h)
        logger.propagate = propagate
    address = None
    with contextlib.suppress(Exception):
        from distributed import get_worker

        address = get_worker().address
    return {"index": task["index"], "files": result["files"], "renders": result.get("renders", {}),
            "timings": result.get("timings", {}), "seconds": time.perf_counter() - t0,
            "worker": f"{socket.gethostname()}:{os.getpid()}", "address": address, "warnings": handler.lines,
            "variant": _INIT["selected"]}


class Serial:
    """Cells one after another in this process."""

    description = "serially in this process"
    workers = 1

    def map(self, tasks):
        for task in tasks:
            yield run_task(task)

    def close(self):
        pass


class DaskExecutor:
    """Cells as Dask tasks; results in the order they finish."""

    def __init__(self, client, cluster=None, threads: int | None = None):
        self.client, self.cluster, self.threads = client, cluster, threads
        info = client.scheduler_info()
        self.workers = len(info.get("workers", {}))
        where = "an embedded LocalCluster" if cluster is not None else f"the Dask scheduler {client.scheduler.address}"
        link = getattr(client, "dashboard_link", None) if _has_bokeh() else None
        self.description = (f"on {where} with {self.workers} worker process{'es' if self.workers != 1 else ''}"
                            + (f" (dashboard {link})" if link else ""))

    def _submit(self, task, near=None):
        return self.client.submit(run_task, {**task, "threads": task.get("threads") or self.threads},
                                  key=f"camsim-{task['name']}-{task['key'][:16]}", pure=False,
                                  **({"workers": [near], "allow_other_workers": True} if near else {}))

    def map(self, tasks):
        """Results as cells finish. Of each render group (``camsim.keys.plan_digest``) the first cell runs
        first; the others follow once it is done, preferably on its worker, where they find its renders in the
        render cache (any worker may take them: the cache key, not the placement, decides what is reused)."""
        from distributed import as_completed

        groups: dict[str, list] = {}
        for task in tasks:
            groups.setdefault(task.get("group") or task["name"], []).append(task)
        futures = {}
        for group, members in groups.items():
            futures[self._submit(members[0])] = group
        done = as_completed(list(futures), loop=self.client.loop)
        try:
            for future in done:
                result = future.result()
                group = futures.pop(future)
                future.release()
                rest = groups.pop(group, [])[1:]
                for task in rest:
                    f = self._submit(task, result.get("address"))
                    futures[f] = f"{group}/{task['name']}"
                    done.add(f)
                yield result
        finally:
            for f in futures:
                f.cancel()

    def close(self):
        with contextlib.suppress(Exception):
            self.client.close(timeout=10)
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close(timeout=10)


def _has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def connect(scheduler: str, timeout_s: float = 5.0) -> DaskExecutor:
    """A client of the scheduler at ``scheduler``; ValueError (one line) when none answers."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - packaging problem
        raise ValueError(f"--scheduler needs dask.distributed ({exc}); run ./setup.sh") from None
    import re

    m = re.fullmatch(r"(?:tcp://)?\[?([^\]/]+?)\]?:(\d+)", scheduler)
    if m:  # a refused connection fails at once (Dask would retry until its timeout)
        try:
            socket.create_connection((m[1], int(m[2])), timeout=timeout_s).close()
        except OSError as exc:
            raise ValueError(f"--scheduler {scheduler}: no Dask scheduler answers "
                             f"({exc.strerror or type(exc).__name__})") from None
    try:
        client = Client(scheduler, timeout=f"{timeout_s}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ValueError(f"--scheduler {scheduler}: no Dask scheduler answers ({reason[:200]})") from None
    return DaskExecutor(client)


def local_cluster(workers: int, directory: Path, threads: int | None = None) -> DaskExecutor:
    """An embedded LocalCluster of ``workers`` processes, one task each; its files under ``directory``."""
    from distributed import Client, LocalCluster

    directory.mkdir(parents=True, exist_ok=True)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0" if _has_bokeh() else None, local_directory=str(directory),
                           silence_logs=logging.ERROR, scheduler_port=0)
    return DaskExecutor(Client(cluster, set_as_default=False), cluster, threads)


def executor(remote: DaskExecutor | None, serial: bool, workers: int | None, cells: int, directory: Path):
    """What runs a sweep's ``cells`` remaining cells (module docstring): ``remote`` (``connect``) if given."""
    from camsim.sensor.noise_model import usable_cores

    if remote is not None:
        return remote
    cores = usable_cores()
    if serial or (workers is None and (cores <= 1 or cells <= 1)):
        return Serial()
    n = workers if workers is not None else min(cores, cells)
    return local_cluster(n, directory, threads=max(1, cores // n))
