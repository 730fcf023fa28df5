"""Mutation testing of camsim's physics: plant each curated bug, run the tests that should catch it, put the file
back. The score says how much of the physics the suite proves.

    python benchmarks/mutation.py [--only ID [ID ...]] [--list] [--timeout 300]

The mutants are in ``benchmarks/mutants.py`` (``MUTANTS``: id, path, old, new, tests, what): plausible bugs of
the kinds a physics review finds (a wrong constant or exponent, a swapped order, a missing correction, a biased
estimator). For each one the file's text with ``old`` (which must occur exactly once) replaced by ``new`` is
written in place, ``python -m pytest -q -x TESTS`` runs with a timeout, and the original bytes and modification
time are written back, also on Ctrl-C or SIGTERM, before the next mutant. Killed: the tests fail or time out.
First the union of the mutants' tests runs once unmutated and must pass, so a kill means the mutant was seen.
Prints one line per mutant (with the first test it failed), the survivors with what they change, and the score
(killed / scored; a mutant whose tests do not import or collect is reported as invalid and not scored).

Not part of CI: it rewrites source files while it runs. Run it on a checkout whose files it mutates are clean
(it refuses otherwise); bytecode is not written during the runs (PYTHONDONTWRITEBYTECODE), so no stale cache of a
mutant survives it.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))


def fail(message: str):
    print(f"mutation: {message}", file=sys.stderr)
    sys.exit(2)


def check(mutants) -> None:
    """Every mutant names a clean, tracked file in which ``old`` occurs exactly once, and compiles mutated."""
    ids = [m["id"] for m in mutants]
    if len(set(ids)) != len(ids):
        fail(f"duplicate mutant ids: {sorted({i for i in ids if ids.count(i) > 1})}")
    paths = sorted({m["path"] for m in mutants})
    dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", *paths], capture_output=True,
                           text=True).stdout.strip()
    if dirty:
        fail(f"these files have uncommitted changes; commit or stash them first:\n{dirty}")
    for m in mutants:
        text = (ROOT / m["path"]).read_text()
        n = text.count(m["old"])
        if n != 1:
            fail(f"{m['id']}: the snippet occurs {n} times in {m['path']} (it must occur once)")
        compile(text.replace(m["old"], m["new"]), m["path"], "exec")


def pytest(tests, timeout_s) -> tuple[str, float, str]:
    """('passed' | 'failed' | 'error' | 'timeout' | 'no tests', seconds, the first failure's summary line) of
    pytest on ``tests``. 'error' (collection or import failed, exit status 2-4) is not a kill: the mutant broke
    the module instead of its physics."""
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-rf", *tests],
                              cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0, ""
    outcome = {0: "passed", 1: "failed", 5: "no tests"}.get(proc.returncode, "error")
    first = next((ln for ln in proc.stdout.splitlines() if ln.startswith("FAILED ")), "")
    return outcome, time.perf_counter() - t0, first[len("FAILED "):][:110]


def run_mutant(m, timeout_s) -> tuple[str, float, str]:
    path = ROOT / m["path"]
    original, stat = path.read_bytes(), path.stat()
    try:
        path.write_text(original.decode().replace(m["old"], m["new"]))
        return pytest(m["tests"], timeout_s)
    finally:
        path.write_bytes(original)
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))


def _interrupt(signum, frame):
    raise KeyboardInterrupt  # run_mutant's finally puts the file back; subprocess.run kills its pytest


def main():
    from mutants import MUTANTS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", metavar="ID", help="run only these mutants")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per test run (default 300)")
    a = ap.parse_args()
    mutants = [m for m in MUTANTS if not a.only or m["id"] in a.only]
    if a.only and len(mutants) != len(set(a.only)):
        fail(f"unknown mutant ids: {sorted(set(a.only) - {m['id'] for m in MUTANTS})}")
    if a.list:
        for m in mutants:
            print(f"{m['id']:<36} {m['path']:<28} {m['what']}")
        return
    check(mutants)
    signal.signal(signal.SIGTERM, _interrupt)
    union = sorted({t.split("::")[0] for m in mutants for t in m["tests"]})
    outcome, seconds, _ = pytest(union, 4 * a.timeout)
    if outcome != "passed":
        fail(f"the unmutated tests do not pass ({outcome}): {' '.join(union)}")
    print(f"unmutated: {len(union)} test files pass ({seconds:.0f} s); {len(mutants)} mutants")
    survivors, invalid, results = [], [], []
    for m in mutants:
        outcome, seconds, first = run_mutant(m, a.timeout)
        if outcome in ("no tests", "error"):  # the mutant breaks its module or names no tests: not scored
            invalid.append(m)
            print(f"INVALID  {m['id']:<36} {seconds:6.1f} s  {outcome}: fix the mutant", flush=True)
            continue
        killed = outcome in ("failed", "timeout")
        results.append(killed)
        if not killed:
            survivors.append(m)
        print(f"{'killed  ' if killed else 'SURVIVED'} {m['id']:<36} {seconds:6.1f} s  {first or outcome}",
              flush=True)
    print(f"\nscore: {sum(results)} of {len(results)} killed ({100 * sum(results) / len(results):.1f} %)")
    for m in survivors:
        print(f"  survivor {m['id']} ({m['path']}): {m['what']}")
    for m in invalid:
        print(f"  invalid {m['id']} ({m['path']}): not scored")


if __name__ == "__main__":
    main()
