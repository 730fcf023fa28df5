"""Resume after SIGKILL (issue 14's closing note: kill point, time saved, byte identity).

`camsim run` of the CI-size default scene (640x480, 20 views, 32 spp as two passes) without the render cache,
killed with SIGKILL once half its renders are in the resume journal, then the same command with --resume; against
an uninterrupted run of the same command. Prints the kill point, the three wall times (each a fresh process) and
whether every output file is byte-identical.

    .venv/bin/python benchmarks/cache_resume.py
"""
from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def main() -> int:
    from conftest import small_calibration_config, write_config

    from camsim import cache, resume

    work = Path(tempfile.mkdtemp(prefix="camsim-bench-resume-"))
    try:
        config = write_config(work / "scene.yaml", small_calibration_config())
        cmd = [sys.executable, "-m", "camsim.cli", "run", str(config), "--quiet", "--no-cache"]
        t0 = time.perf_counter()
        subprocess.run([*cmd, "--out", str(work / "reference")], check=True, capture_output=True)
        full = time.perf_counter() - t0
        out = work / "out"
        t0 = time.perf_counter()
        proc = subprocess.Popen([*cmd, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        journal = cache.RenderStore(resume.journal_dir(out))
        while len(journal.entries()) < 20:
            if proc.poll() is not None:
                raise SystemExit("the run ended before it could be killed")
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        killed_after = time.perf_counter() - t0
        kept = len(journal.entries())
        t0 = time.perf_counter()
        again = subprocess.run([*cmd, "--out", str(out), "--resume"], check=True, capture_output=True, text=True)
        resumed = time.perf_counter() - t0
        line = next(l for l in again.stdout.splitlines() if l.startswith("renders: "))
        ref = {p.relative_to(work / "reference"): p.read_bytes() for p in (work / "reference").rglob("*") if p.is_file()}
        got = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
        same = ref.keys() == got.keys() and all(ref[k] == got[k] for k in ref)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print("CI-size default run (640x480, 20 views = 40 renders), no render cache")
    print(f"uninterrupted: {full:.1f} s; killed (SIGKILL) after {killed_after:.1f} s with {kept} of 40 renders in the "
          f"journal; --resume: {resumed:.1f} s ({line})")
    print(f"--resume takes {resumed:.1f} s instead of {full:.1f} s for a rerun from scratch: {full - resumed:.1f} s "
          f"saved ({100 * (full - resumed) / full:.0f} %); kill + resume {killed_after + resumed:.1f} s against "
          f"kill + rerun {killed_after + full:.1f} s")
    print(f"outputs byte-identical to the uninterrupted run: {'yes' if same else 'NO'} ({len(got)} files)")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
