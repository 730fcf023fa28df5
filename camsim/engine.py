"""The one execution engine of ``camsim sweep`` and the studies (``camsim study dof | exposure | dolly``).

Work is a list of *cells*, each a task (a dict of plain data) that ``camsim.distributed.run_task`` runs through
the function it names (``fn``: a sweep cell's ``camsim run``, a study's group of settings that share a render)
and that returns the cell's files. A ``Session`` runs the cells that are not finished yet, serially, on an
embedded Dask ``LocalCluster`` or on a Dask cluster (``camsim.distributed``), with one progress bar over the
cells and their renders made and taken from the render cache. Every finished cell is kept in the command's
resume journal beside ``--out`` (``camsim.resume``) as it arrives: its files in ``cells/NAME/``, then its record
(with the cell's key, ``camsim.keys.inputs_digest``: everything it depends on, files by their bytes) in
``timings/NAME.json``; a cell is finished when its record holds its key, so ``--resume`` after an interruption runs
only what is missing, and a cell whose inputs changed since is run again (and named). The caller reads the cells'
files back (``Session.files``) and writes its outputs; the journal is discarded once they are in place.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from camsim.calibrate import jsonio


MANY_CELLS = 100  # from this many cells to run, the time they take at the first cell's pace is printed


def add_arguments(p: argparse.ArgumentParser, what: str = "cells") -> None:
    """--resume, where the cells run (--scheduler | --workers | --serial) and the render cache's arguments."""
    from . import cache

    p.add_argument("--resume", action="store_true",
                   help=f"continue an interrupted command of the same --out: its finished {what} are kept beside "
                        "--out (.NAME.camsim-resume) and not run again")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", type=_scheduler,
                       help=f"run the {what} on an existing Dask cluster (tcp://HOST:8786)")
    where.add_argument("--workers", type=int, metavar="N",
                       help="worker processes of the embedded Dask LocalCluster (default: one per usable core)")
    where.add_argument("--serial", action="store_true", help=f"run the {what} one after another in this process")
    cache.add_arguments(p)


def _scheduler(text: str) -> str:
    """argparse type of --scheduler: refused at once (an empty one too) unless it reads as an address."""
    from .distributed import scheduler_address

    try:
        scheduler_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def check_arguments(args) -> None:
    if args.workers is not None and not 1 <= args.workers <= 4096:
        raise ValueError(f"--workers must be 1-4096; got {args.workers}")


def array_bytes(a: np.ndarray) -> bytes:
    """``a`` as .npy bytes (exact: a cell's arrays cross processes and the journal unchanged)."""
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(a), allow_pickle=False)
    return buf.getvalue()


def array_of(data: bytes) -> np.ndarray:
    return np.load(io.BytesIO(data), allow_pickle=False)


def json_bytes(value) -> bytes:
    """JSON whose floats read back bit for bit (Python's repr; NaN and inf as JavaScript's literals)."""
    return json.dumps(value, sort_keys=False).encode()


class Session:
    """The cells of one command (``session``): ``run`` them, then read their files back by name."""

    def __init__(self, journal: Path, args, cache, command: str):
        self.journal, self.args, self.cache, self.command = journal, args, cache, command
        self.cells_dir = journal / "cells"
        self.records: dict[str, dict] = {}
        self.made = self.reused = self.resumed = 0
        self.warnings: list[str] = []

    def _record(self, name: str) -> dict | None:
        with contextlib.suppress(OSError, ValueError):
            record = jsonio.loads((self.journal / "timings" / f"{name}.json").read_text())
            if isinstance(record, dict) and (self.cells_dir / name).is_dir():
                return record
        return None

    def finished(self) -> list[Path]:
        with contextlib.suppress(OSError):
            return [p for p in self.cells_dir.iterdir() if p.is_dir() and not p.name.startswith(".")]
        return []

    def run(self, tasks: list[dict], desc: str, quiet: bool = False) -> None:
        """Run the ``tasks`` (each with ``index``, ``name``, ``key``, ``fn``, optional ``group``) that the
        journal does not hold yet. Cache, scratch and variant fields are added here."""
        from tqdm import tqdm

        from . import distributed, resume

        done, changed = [], []
        for task in tasks:
            record = self._record(task["name"])
            if record is not None and record.get("key") == task["key"]:
                self.records[task["name"]] = {**record, "resumed": True}
                done.append(task["name"])
            elif record is not None:
                changed.append(task["name"])
        todo = [t for t in tasks if t["name"] not in self.records]
        self.resumed = len(done)
        if changed:
            print(f"camsim: {desc}: {len(changed)} finished {'cell' if len(changed) == 1 else 'cells'} of the "
                  f"interrupted command had other inputs (an edited config or file it reads) and run again: "
                  + ", ".join(changed[:5]) + (f" and {len(changed) - 5} more" if len(changed) > 5 else ""),
                  file=sys.stderr)
        if not todo:
            return
        remote = distributed.connect(self.args.scheduler) if self.args.scheduler is not None else None  # first
        self.journal.mkdir(parents=True, exist_ok=True)
        if not (self.journal / resume.MARKER).exists():
            (self.journal / resume.MARKER).write_text(resume.marker_text(self.command), encoding="utf-8")
        for sub in ("cells", "timings"):
            (self.journal / sub).mkdir(exist_ok=True)
        shutil.rmtree(self.journal / "scratch", ignore_errors=True)  # work of killed cells
        runner = distributed.executor(remote, self.args.serial, self.args.workers, len(todo), self.journal / "dask")
        unit = "cell" if len(tasks) == 1 else "cells"
        print(f"camsim: {desc}: {len(todo)} of {len(tasks)} {unit} to run"
              + (f" ({len(done)} finished earlier)" if done else "") + f", {runner.description}", file=sys.stderr)
        bar = tqdm(total=len(tasks), initial=len(done), desc=desc, unit="cell",
                   disable=True if quiet else None, file=sys.stderr)
        common = {"cache": str(self.cache.root) if self.cache is not None else None,
                  "cache_max_bytes": self.cache.max_bytes if self.cache is not None else None,
                  "scratch": str(self.journal / "scratch"), "variant": "auto"}
        names = {t["index"]: t for t in todo}
        try:
            for result in runner.map([{**common, **t} for t in todo]):
                task = names[result["index"]]
                self._write_cell(task["name"], result["files"])
                record = {"key": task["key"], "worker": result["worker"], "variant": result["variant"],
                          "seconds": result["seconds"],
                          **result["timings"], "renders_made": result["renders"].get("misses", 0),
                          "renders_reused": result["renders"].get("hits", 0)}
                (self.journal / "timings" / f"{task['name']}.json").write_text(json.dumps(record))
                self.records[task["name"]] = record
                self.made += record["renders_made"]
                self.reused += record["renders_reused"]
                self.warnings += [f"{task['name']}: {w}" for w in result["warnings"]]
                if len(self.records) == len(done) + 1 and len(todo) >= MANY_CELLS:
                    total = result["seconds"] * len(todo) / max(1, runner.workers)
                    about = f"{total / 60:.0f} min" if total < 7200 else f"{total / 3600:.1f} h"
                    print(f"camsim: {desc}: the first cell took {result['seconds']:.1f} s; at that pace the "
                          f"{len(todo)} cells take about {about} on {runner.workers} worker"
                          f"{'s' if runner.workers != 1 else ''}", file=sys.stderr)
                bar.set_postfix_str(f"renders: {self.made} made, {self.reused} cached", refresh=False)
                bar.update()
        finally:
            bar.close()
            runner.close()

    def _write_cell(self, name: str, files: dict) -> None:
        """The cell's files into ``cells/name`` in one rename."""
        from .outdir import disk_full, full_error

        tmp = self.cells_dir / f".{name}.tmp-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        try:
            for rel, data in files.items():
                path = tmp / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)
            tmp.mkdir(exist_ok=True)
        except BaseException as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            if disk_full(exc):
                raise full_error(self.cells_dir, f"the files of {name} into the resume journal") from None
            raise
        final = self.cells_dir / name
        if final.exists():
            shutil.rmtree(final)  # an unfinished or another config's cell of an earlier command, in the journal
        os.rename(tmp, final)

    @property
    def variant(self) -> str:
        """The Mitsuba variant the cells ran on ('auto' where they ran on several, or an older journal's cells
        do not say): what a study's config.resolved.yaml records."""
        ran = {r.get("variant", "auto") for r in self.records.values()}
        return ran.pop() if len(ran) == 1 else "auto"

    def folder(self, name: str) -> Path:
        return self.cells_dir / name

    def files(self, name: str) -> "Folder":
        return Folder(self.cells_dir / name)

    def show_warnings(self) -> None:
        """The cells' warnings, each text once with the cells that gave it (at most 5 texts)."""
        from .log import warn

        by_text: dict[str, list[str]] = {}
        for w in sorted(self.warnings, key=lambda w: w.split(": ", 1)[0]):  # cell order, not finishing order
            cell, text = w.split(": ", 1)
            by_text.setdefault(text, []).append(cell)
        lines = [f"{', '.join(cells[:3])}{f' and {len(cells) - 3} more cells' if len(cells) > 3 else ''}: {text}"
                 for text, cells in by_text.items()]
        warn(lines[:5])
        if len(lines) > 5:
            warn([f"and {len(lines) - 5} other warnings from the cells' runs"])


class Folder:
    """A cell's files by relative path."""

    def __init__(self, root: Path):
        self.root = root

    def get(self, name):
        try:
            return (self.root / name).read_bytes()
        except OSError:
            return None

    def json(self, name):
        return json.loads((self.root / name).read_bytes())

    def array(self, name) -> np.ndarray:
        return array_of((self.root / name).read_bytes())


@contextlib.contextmanager
def session(out: Path, command: str, args):
    """A ``Session`` whose journal is ``out``'s (``camsim.resume``): kept, with a message, when the body fails;
    discarded when it succeeds (the body has written the outputs by then)."""
    from . import resume
    from .cache import of_arguments

    check_arguments(args)
    cache = of_arguments(args)
    journal, _ = resume.open_journal(out, command, args.resume)
    s = Session(journal, args, cache, command)
    with resume.kept_on_failure(journal, lambda: len(s.finished()) and f"{len(s.finished())} finished cells"):
        yield s
    resume.discard(out)
