#!/usr/bin/env bash
# Sets up camsim on a fresh machine: a libLLVM >= 16 for Dr.Jit's LLVM backend, a virtual environment in .venv,
# and the package with its test dependencies. Safe to run again. With --mrcal also .venv-mrcal, mrcal for the
# calibrator benchmark (benchmarks/calibrators.py), under the first Python 3.12+ found (mrcal's wheels need one;
# its GUI dependency pyfltk does not build, so mrcal goes in --no-deps beside what it imports); none: a note.
set -euo pipefail
cd "$(dirname "$0")"
MRCAL=0
for arg in "$@"; do
    case "$arg" in
        --mrcal) MRCAL=1 ;;
        *) echo "setup: unknown option $arg (allowed: --mrcal)" >&2; exit 2 ;;
    esac
done

have_llvm() {
    for f in /usr/lib/x86_64-linux-gnu/libLLVM.so.{2,1}[0-9]* /usr/lib/x86_64-linux-gnu/libLLVM-{1[6-9],2[0-9]}.so \
             /usr/lib/llvm-{1[6-9],2[0-9]}/lib/libLLVM*.so* /usr/local/lib/libLLVM*.so*; do
        [ -e "$f" ] && return 0
    done
    [ -n "${DRJIT_LIBLLVM_PATH:-}" ] && [ -e "$DRJIT_LIBLLVM_PATH" ]
}

if ! have_llvm && ! command -v nvidia-smi >/dev/null 2>&1; then
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
        echo "setup: installing libllvm19 (Dr.Jit's LLVM backend needs libLLVM >= 16)"
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
    else
        echo "setup: no libLLVM >= 16 found. Install one (Debian/Ubuntu: 'sudo apt-get install libllvm19')," >&2
        echo "       or point DRJIT_LIBLLVM_PATH at a libLLVM.so of version 16 or newer, then run this again." >&2
        exit 1
    fi
fi

PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e ".[test]"
.venv/bin/python -c "import camsim.renderer.variant as v; print('setup: camsim ready,', v.describe())"

install_mrcal() {
    [ -x .venv-mrcal/bin/python ] || "$1" -m venv .venv-mrcal || return 1
    .venv-mrcal/bin/python -m pip install -q --upgrade pip >/dev/null || return 1
    if ! .venv-mrcal/bin/python -c "import mrcal" >/dev/null 2>&1; then
        # its dependencies first, then mrcal alone: pip's check would otherwise report the missing pyfltk
        .venv-mrcal/bin/python -m pip install -q numpy numpysane scipy gnuplotlib shapely pyyaml \
            opencv-python-headless || return 1
        .venv-mrcal/bin/python -m pip install -q --no-deps "mrcal==2.5.*" || return 1
    fi
    .venv-mrcal/bin/python -c "import mrcal; print('setup: mrcal ready in .venv-mrcal')"
}

if [ "$MRCAL" = 1 ]; then
    MPY=""
    for c in python3.13 python3.12 "$HOME"/.pyenv/versions/3.1[23]*/bin/python3; do
        if "$c" -c 'import sys; assert sys.version_info >= (3, 12)' >/dev/null 2>&1; then MPY=$c; break; fi
    done
    if [ -z "$MPY" ]; then
        echo "setup: no Python 3.12+ found; mrcal (benchmarks/calibrators.py) is left out"
    elif ! install_mrcal "$MPY"; then   # optional: camsim works without it; the benchmark's column says so
        echo "setup: mrcal could not be installed under $MPY; benchmarks/calibrators.py runs without it" >&2
    fi
fi
