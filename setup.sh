#!/usr/bin/env bash
# Sets up camsim on a fresh machine: a libLLVM >= 16 for Dr.Jit's LLVM backend, a virtual environment in .venv,
# and the package with its test dependencies. Safe to run again.
set -euo pipefail
cd "$(dirname "$0")"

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
