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

import asyncio
import contextlib
import logging
import os
import re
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


# A scheduler's address: a network protocol Dask speaks between machines, a host (name, IPv4 or [IPv6]), a port.
_ADDRESS = re.compile(r"(?:(?P<scheme>[A-Za-z0-9+.-]+)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(?P<port>\d+)")
SCHEMES = ("tcp", "tls", "ws", "wss")


def scheduler_address(text: str) -> tuple[str, str, int]:
    """(scheme, host, port) of a --scheduler address ``[tcp://]HOST:PORT``; ValueError saying what is allowed."""
    m = _ADDRESS.fullmatch(text.strip())
    if not m or (m["scheme"] or "tcp") not in SCHEMES or not 1 <= int(m["port"]) <= 65535:
        raise ValueError(f"{text!r} is not a Dask scheduler address: give [tcp://]HOST:PORT (tls://, ws:// and "
                         "wss:// too), e.g. tcp://10.0.0.5:8786, a port 1-65535")
    return (m["scheme"] or "tcp"), m["host"].strip("[]"), int(m["port"])


def connect(scheduler: str, timeout_s: float = 5.0) -> DaskExecutor:
    """A client of the scheduler at ``scheduler``; ValueError (one line) when none answers."""
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - packaging problem
        raise ValueError(f"--scheduler needs dask.distributed ({exc}); run ./setup.sh") from None

    scheme, host, port = scheduler_address(scheduler)
    address = f"{scheme}://{host if ':' not in host else f'[{host}]'}:{port}"
    try:  # a refused connection fails at once (Dask would retry until its timeout)
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise ValueError(f"--scheduler {scheduler}: no Dask scheduler answers "
                         f"({exc.strerror or type(exc).__name__})") from None
    try:
        asyncio.run(asyncio.wait_for(_identity(address, timeout_s), timeout_s))
        client = Client(address, timeout=f"{timeout_s}s", set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - every way a connection fails (OSError, TLS, a websocket's own)
        reason = " ".join(str(exc).split()) or f"no Dask handshake within {timeout_s:g} s"
        raise ValueError(f"--scheduler {scheduler}: no Dask scheduler answers ({reason[:200]})") from None
    return DaskExecutor(client)


async def _identity(address: str, timeout_s: float) -> dict:
    """The scheduler's identity, asked over one connection: a server that is not Dask's never answers Dask's
    handshake, and Dask's Client would wait for it without end (its timeout covers the connection only)."""
    from distributed.comm import connect as comm_connect
    from distributed.security import Security

    comm = await comm_connect(address, timeout=timeout_s, **Security().get_connection_args("client"))
    try:
        await comm.write({"op": "identity"})
        return await comm.read()
    finally:
        comm.abort()


def local_cluster(workers: int, directory: Path, threads: int | None = None) -> DaskExecutor:
    """An embedded LocalCluster of ``workers`` processes, one task each; its files under ``directory``."""
    import dask
    from distributed import Client, LocalCluster

    directory.mkdir(parents=True, exist_ok=True)
    # The scheduler and the nannies keep their scratch space and lock files under Dask's temporary-directory
    # (default $TMPDIR): here, beside --out, so nothing is written elsewhere.
    with dask.config.set({"temporary-directory": str(directory)}):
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
