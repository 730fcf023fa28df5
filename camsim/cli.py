"""The ``camsim`` command line: run, calibrate, validate, schema, and the commands in ``EXTENSIONS``."""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

USAGE_ERROR = 2

# Commands that live in their own module: "WORDS" -> module with ``add_arguments(parser)`` and
# ``main(args) -> int``. The module is imported only when its command runs (keeps ``camsim --help`` fast).
EXTENSIONS = {
    "calibrate colour": ("camsim.commands.calibrate_colour", "colour calibration from a ColorChecker image"),
    "calibrate radiometric": ("camsim.commands.calibrate_radiometric",
                              "EMVA 1288 radiometric calibration from flat-field frames"),
    "undistort": ("camsim.commands.undistort", "undistort (and rectify) images with a camera model"),
    "measure": ("camsim.commands.measure", "pixels -> 3D points on a known plane, and distances"),
    "study dof": ("camsim.studies.dof", "depth-of-field sweep: f-number x focus distance"),
    "study exposure": ("camsim.studies.exposure", "exposure sweep: f-number x exposure time x ISO"),
    "study dolly": ("camsim.studies.dolly", "dolly zoom: perspective versus viewpoint"),
}


def _board(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d+)[xX](\d+)", text)
    if not m or min(int(m.group(1)), int(m.group(2))) < 2:
        raise argparse.ArgumentTypeError(f"--board must be COLSxROWS of inner corners, e.g. 9x6; got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="camsim", description="Physically based camera simulator.")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="render, simulate the sensor, write images, calibrate, compare with truth")
    r.add_argument("config", type=Path)
    r.add_argument("--out", type=Path, required=True, help="output folder (replaced when the run succeeds)")
    r.add_argument("--seed", type=int, help="override the config's seed")
    r.add_argument("--quiet", action="store_true", help="no progress bars")

    c = sub.add_parser("calibrate", help="calibrate a camera from checkerboard photos (no renderer needed)")
    c.add_argument("images", nargs="+", type=Path, help="JPEG/PNG/TIFF or camera raw files")
    c.add_argument("--board", type=_board, default=(9, 6), help="inner corners COLSxROWS (default 9x6)")
    c.add_argument("--square-mm", type=float, default=25.0, help="square size in mm (default 25)")
    c.add_argument("--out", type=Path, default=Path("calibration"), help="output folder (default ./calibration)")
    c.add_argument("--truth", type=Path, help="camera.json to compare the estimate with")
    c.add_argument("--fix-aspect-ratio", action="store_true", help="constrain fx/fy (OpenCV FIX_ASPECT_RATIO)")
    c.add_argument("--detector", choices=("sb", "classic"), default="sb")
    c.add_argument("--quiet", action="store_true")

    v = sub.add_parser("validate", help="check a config without running it")
    v.add_argument("config", type=Path)

    sub.add_parser("schema", help="print the JSON Schema of the config (for editors)")
    p.epilog = "more commands: " + "; ".join(f"camsim {k} ({h})" for k, (_, h) in EXTENSIONS.items())
    return p


def _extension(argv: list[str]):
    """(words, module, rest of argv) when argv starts with an extension command, else None."""
    import importlib

    for n in (2, 1):
        words = " ".join(argv[:n])
        if len(argv) >= n and words in EXTENSIONS:
            module = importlib.import_module(EXTENSIONS[words][0])
            return words, module, argv[n:]
    if argv and argv[0] == "study":
        names = ", ".join(k.split()[1] for k in EXTENSIONS if k.startswith("study "))
        got = f"got {argv[1]!r}" if len(argv) > 1 else "none given"
        raise SystemExit(_fail(f"study must be one of: {names}; {got}"))
    return None


def _fail(message: str, status: int = USAGE_ERROR) -> int:
    print(f"camsim: error: {message}", file=sys.stderr)
    return status


def _cmd_run(args) -> int:
    from . import config
    from .report import run_summary
    from .run import resolve_views, lens_of, run

    cfg = config.load(args.config)
    if args.seed is not None:
        cfg = config.with_seed(cfg, args.seed)
    resolve_views(cfg, lens_of(cfg))  # geometry errors before anything is rendered or written
    result = run(cfg, args.out, progress=not args.quiet)
    print(run_summary(cfg, result))
    return 0


def _cmd_calibrate(args) -> int:
    from camsim.calibrate import pipeline

    if args.square_mm <= 0:
        return _fail(f"--square-mm must be > 0; got {args.square_mm}")
    for path in list(args.images) + ([args.truth] if args.truth else []):
        if not path.is_file():
            return _fail(f"{path}: no such file")
    result = pipeline.calibrate_images(args.images, pattern=args.board, square_mm=args.square_mm, out_dir=args.out,
                                       truth_path=args.truth, fix_aspect_ratio=args.fix_aspect_ratio,
                                       detector=args.detector, progress=not args.quiet)
    print(result.summary())
    print(f"results written to {args.out}/")
    return 0


def _cmd_validate(args) -> int:
    from . import config
    from .run import lens_of, resolve_views

    cfg = config.load(args.config)
    views = resolve_views(cfg, lens_of(cfg))
    print(f"{args.config}: valid ({len(cfg.targets)} target(s), {len(views)} view(s), "
          f"{cfg.camera.resolution[0]}x{cfg.camera.resolution[1]} px)")
    return 0


def _cmd_schema(args) -> int:
    from . import config

    print(json.dumps(config.json_schema(), indent=2))
    return 0


def main(argv=None) -> int:
    from .config import ConfigError

    argv = list(sys.argv[1:] if argv is None else argv)
    ext = _extension(argv)
    if ext is not None:
        words, module, rest = ext
        p = argparse.ArgumentParser(prog=f"camsim {words}", description=EXTENSIONS[words][1])
        module.add_arguments(p)
        args = p.parse_args(rest)
        args.command, run_command = words, module.main
    else:
        args = _parser().parse_args(argv)
        run_command = {"run": _cmd_run, "calibrate": _cmd_calibrate, "validate": _cmd_validate,
                       "schema": _cmd_schema}[args.command]
    try:
        return run_command(args)
    except ConfigError as exc:
        return _fail(str(exc))
    except (ValueError, FileNotFoundError) as exc:
        # Bad input files and arguments; the run/validate paths report config problems as ConfigError.
        if args.command in ("run", "validate", "schema"):
            raise
        return _fail(str(exc))
    except KeyboardInterrupt:
        return _fail("interrupted; nothing was written", 130)
    except Exception as exc:  # noqa: BLE001 - the renderer's own failure modes
        from camsim.renderer.variant import RendererUnavailable

        if isinstance(exc, RendererUnavailable):
            return _fail(str(exc), 1)
        raise


if __name__ == "__main__":
    sys.exit(main())
