"""The ``camsim`` command line.

    camsim run | validate CONFIG | schema
    camsim calibrate [geometric] IMAGES... | calibrate colour (color) SOURCE | calibrate radiometric CONFIG
        | calibrate coverage CONFIG
    camsim study dof | exposure | dolly CONFIG
    camsim sweep SWEEP
    camsim undistort IMAGES... | measure | lens LENS | score ESTIMATE --truth RUN | dataset SOURCE
    camsim cache info | clear

Every refusal is one line on stderr, ``camsim: error: ...``, with exit status 2 (bad input, bad arguments, an
output folder that cannot be used) and nothing written; a stage that fails after the work is kept exits 1;
Ctrl-C, SIGTERM and SIGHUP clean up and exit 128 + the signal number. No traceback is shown unless
CAMSIM_TRACEBACK=1 is set.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from .log import clean

USAGE_ERROR = 2
FAILED = 1

# (words, the camsim.commands module with add_arguments(parser) and main(args) -> int, help). Modules are
# imported when the parser is built; they import their heavy dependencies (Mitsuba, OpenCV, colour-science) inside
# main.
COMMANDS = (
    (("run",), "camsim.commands.run", "render, simulate the sensor, write images, calibrate, compare with truth"),
    (("validate",), "camsim.commands.validate", "check a config as a run would, without rendering"),
    (("schema",), "camsim.commands.schema", "print the JSON Schema of the config (for editors)"),
    (("calibrate", "geometric"), "camsim.commands.calibrate_geometric",
     "calibrate a camera from checkerboard photos (no renderer needed)"),
    (("calibrate", "colour"), "camsim.commands.calibrate_colour", "colour calibration from a ColorChecker image"),
    (("calibrate", "radiometric"), "camsim.commands.calibrate_radiometric",
     "EMVA 1288 radiometric calibration from rendered flat fields"),
    (("calibrate", "rolling-shutter"), "camsim.commands.calibrate_rolling_shutter",
     "the line delay of a rolling shutter from a run's frames of one steady motion"),
    (("calibrate", "coverage"), "camsim.commands.calibrate_coverage",
     "Monte Carlo check of the reported calibration uncertainty over N noise realisations"),
    (("study", "dof"), "camsim.commands.study", "depth-of-field sweep: f-number x focus distance"),
    (("study", "exposure"), "camsim.commands.study", "exposure sweep: f-number x exposure time x ISO"),
    (("study", "dolly"), "camsim.commands.study", "dolly zoom: perspective versus viewpoint"),
    (("undistort",), "camsim.commands.undistort", "undistort (and rectify) images with a camera model"),
    (("lens",), "camsim.commands.lens", "a real lens prescription: first-order data, distortion, illumination, spots"),
    (("score",), "camsim.commands.score", "score a camera estimate (any calibrator's file) against a run's truth"),
    (("dataset",), "camsim.commands.dataset", "a run's views as Kalibr, mrcal, COLMAP or OpenCV input, with the truth"),
    (("measure",), "camsim.commands.measure", "pixels -> 3D points on a known plane, and distances"),
    (("sweep",), "camsim.commands.sweep", "sweep config keys (axes): one run per cell, one table; Dask, resumable"),
    (("cache", "info"), "camsim.commands.cache", "the render cache: folder, entries, size and limit"),
    (("cache", "clear"), "camsim.commands.cache", "remove the render cache's entries"),
)
ALIASES = {("calibrate", "colour"): ["color"]}
GROUPS = {"calibrate": "calibrate a camera: geometric (the default), colour, radiometric, rolling-shutter; coverage",
          "study": "parameter sweeps with tables and plots",
          "cache": "the render cache (renders reused by content): info, clear"}


class Interrupted(BaseException):
    """Ctrl-C (SIGINT), SIGTERM or SIGHUP: unwinds like KeyboardInterrupt, so every staging folder is removed."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block)."""

    def error(self, message):
        sys.exit(fail(f"{self.prog}: {message} (see {self.prog} --help)"))


def build_parser() -> argparse.ArgumentParser:
    width = max(len(" ".join(w)) for w, _, _ in COMMANDS) + 8
    names = {w: " ".join(w) + (f" ({', '.join(ALIASES[w])})" if w in ALIASES else "") for w, _, _ in COMMANDS}
    every = "\n".join(f"  camsim {names[w]:<{width}}{h}" for w, _, h in COMMANDS)
    parser = _Parser(prog="camsim", description="Physically based camera simulator: spectral rendering through a "
                     "physical lens, sensor model, calibration against ground truth.",
                     epilog=f"every command (each has --help):\n{every}",
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    from .outdir import camsim_version

    parser.add_argument("--version", action="version", version=f"camsim {camsim_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    groups = {}
    for words, module_name, help_text in COMMANDS:
        target = sub
        if len(words) == 2:
            if words[0] not in groups:
                group = sub.add_parser(words[0], help=GROUPS[words[0]], description=GROUPS[words[0]])
                groups[words[0]] = group.add_subparsers(dest="subcommand", metavar="SUBCOMMAND", required=True,
                                                        parser_class=_Parser)
            target = groups[words[0]]
        p = target.add_parser(words[-1], help=help_text, description=help_text, aliases=ALIASES.get(words, []))
        module = importlib.import_module(module_name)
        module.add_arguments(p)
        p.set_defaults(handler=module.main, words=" ".join(words))
    return parser


def _normalise(argv: list[str]) -> list[str]:
    """``camsim calibrate IMAGES...`` is ``camsim calibrate geometric IMAGES...``."""
    if argv[:1] == ["calibrate"] and len(argv) > 1:
        known = {w[1] for w, _, _ in COMMANDS if w[0] == "calibrate"} | {"color", "-h", "--help"}
        if argv[1] not in known:
            return ["calibrate", "geometric", *argv[1:]]
    return argv


def fail(message: str, status: int = USAGE_ERROR) -> int:
    """Print ``message`` as one line (newlines and control characters escaped) and return ``status``."""
    print(f"camsim: error: {clean(message)}", file=sys.stderr)
    return status


def _run(args) -> int:
    from .outdir import INSTALLED
    from .resume import KEPT

    INSTALLED.clear()
    KEPT.clear()
    _RECEIVED.clear()
    try:
        return args.handler(args)
    except BaseException as exc:  # noqa: BLE001 - every failure is one line; CAMSIM_TRACEBACK=1 shows where
        if _RECEIVED:  # a signal, however its exception surfaced (Dr.Jit wraps one raised in its render callback)
            return _interrupted(_RECEIVED[-1])
        return _report(exc)


def _report(exc: BaseException) -> int:
    """The one line (and exit status) of a command's failure."""
    from camsim.renderer.variant import RendererUnavailable

    from .config import ConfigError
    from .outdir import OutError, RunFailed

    if isinstance(exc, ConfigError):
        for line in exc.lines:
            fail(line)
        return USAGE_ERROR
    if isinstance(exc, BrokenPipeError):  # the reader of stdout went away (camsim schema | head)
        return 0
    if isinstance(exc, (OutError, ValueError, OSError)):
        from .resume import kept_message

        return fail((_oserror_text(exc) if isinstance(exc, OSError) else str(exc)) + kept_message())
    if isinstance(exc, (RunFailed, RendererUnavailable)):
        return fail(str(exc), FAILED)
    if isinstance(exc, (KeyboardInterrupt, Interrupted)):
        return _interrupted(exc.signum if isinstance(exc, Interrupted) else signal.SIGINT)
    if isinstance(exc, MemoryError):
        return fail("out of memory; use a smaller camera.resolution or fewer spectral bands", FAILED)
    if os.environ.get("CAMSIM_TRACEBACK") or not isinstance(exc, Exception):
        raise exc
    return fail(f"internal error ({type(exc).__name__}: {exc}); please report it (CAMSIM_TRACEBACK=1 shows where)",
                FAILED)


def _interrupted(signum: int) -> int:
    from .outdir import INSTALLED

    from .resume import kept_message

    done = f"the results were already written to {INSTALLED[-1]}/" if INSTALLED else \
        "nothing was written (an earlier output at --out is kept as it was)" + kept_message()
    return fail(f"interrupted by {signal.Signals(signum).name}; {done}", 128 + signum)


def _oserror_text(exc: OSError) -> str:
    name = f"{exc.filename}: " if exc.filename else ""
    return f"{name}{exc.strerror or exc}"


_RECEIVED: list[int] = []  # signals this command received (an exception raised in a native callback gets wrapped)


def _raise_interrupted(signum, frame):
    _RECEIVED.append(signum)
    raise Interrupted(signum)


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """Library warnings (numpy, OpenCV bindings) as one 'camsim: warning:' line, not two with the source line."""
    print(f"camsim: warning: {category.__name__}: {clean(message)}", file=sys.stderr)


def main(argv=None) -> int:
    import warnings

    argv = _normalise(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    if not argv:
        parser.print_help(sys.stderr)
        return USAGE_ERROR
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error already reported in one line
        return exc.code if isinstance(exc.code, int) else 0
    from .log import command_line_handler, logger
    from .outdir import SIGNALS

    previous, show = {}, warnings.showwarning
    warnings.showwarning = _one_line_warning
    handler, propagate = command_line_handler(), logger.propagate
    logger.addHandler(handler)
    logger.propagate = False  # the command's own line only, not also the root logger's
    try:
        for signum in SIGNALS:
            previous[signum] = signal.signal(signum, _raise_interrupted)
    except ValueError:  # not the main thread (an embedding application): leave its signals alone
        previous = {}
    try:
        return _run(args)
    finally:
        warnings.showwarning = show
        logger.removeHandler(handler)
        logger.propagate = propagate
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        try:
            sys.stdout.flush()
        except BrokenPipeError:
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - the reader went away; exit quietly


if __name__ == "__main__":
    sys.exit(main())
