"""Mitsuba variant selection and the libLLVM that Dr.Jit's LLVM backend needs.

``cuda_ad_spectral`` is used when an NVIDIA GPU is usable, else ``llvm_ad_spectral``. Dr.Jit's LLVM backend needs
libLLVM >= 16 (Debian 12's LLVM 15 fails with "Cannot select: fmaximum"), so a suitable library is looked up and
passed through ``DRJIT_LIBLLVM_PATH`` before Mitsuba is imported.
"""
from __future__ import annotations

import glob
import os
import re
import shutil

MIN_LLVM = 16
_SEARCH = (
    "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
    "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/local/lib/libLLVM*.so*",
    "/opt/homebrew/opt/llvm/lib/libLLVM*.dylib",
    "/usr/local/opt/llvm/lib/libLLVM*.dylib",
)
_state: dict = {}


class RendererUnavailable(RuntimeError):
    """Raised with a message saying what to install when no Mitsuba backend can run."""


def _llvm_major(path: str) -> int | None:
    m = re.search(r"(?:libLLVM[-.]|llvm-)(\d+)", path)
    return int(m.group(1)) if m else None


def find_libllvm() -> str | None:
    """Newest libLLVM >= 16 on this machine, or the one ``DRJIT_LIBLLVM_PATH`` names."""
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env and os.path.exists(env):
        return env
    found = []
    for pattern in _SEARCH:
        for path in glob.glob(pattern):
            major = _llvm_major(path)
            if major is not None and major >= MIN_LLVM:
                found.append((major, len(path), path))
    return max(found)[2] if found else None


def _cuda_usable() -> bool:
    if os.environ.get("CAMSIM_NO_CUDA"):
        return False
    return shutil.which("nvidia-smi") is not None or os.path.exists("/dev/nvidia0")


def select(variant: str = "auto"):
    """Import Mitsuba with ``variant`` ('auto', 'cuda_ad_spectral' or 'llvm_ad_spectral') and return the module."""
    if _state.get("variant") and variant in ("auto", _state["variant"]):
        return _state["mi"]
    candidates = ["cuda_ad_spectral", "llvm_ad_spectral"] if variant == "auto" else [variant]
    if variant == "auto" and not _cuda_usable():
        candidates = ["llvm_ad_spectral"]
    if any(c.startswith("llvm") for c in candidates) and "DRJIT_LIBLLVM_PATH" not in os.environ:
        lib = find_libllvm()
        if lib:
            os.environ["DRJIT_LIBLLVM_PATH"] = lib
    try:
        import mitsuba as mi
    except ImportError as exc:  # pragma: no cover - packaging problem
        raise RendererUnavailable(f"Mitsuba is not installed ({exc}); run ./setup.sh") from exc
    errors = []
    for cand in candidates:
        if cand.startswith("llvm") and not os.environ.get("DRJIT_LIBLLVM_PATH"):
            errors.append(f"{cand}: no libLLVM >= {MIN_LLVM} found")
            continue
        try:
            mi.set_variant(cand)
            import drjit as dr
            # A tiny kernel proves the backend really runs (a wrong libLLVM fails here, not mid-render).
            dr.eval(mi.Float(1.0) + dr.opaque(mi.Float, 1.0))
        except Exception as exc:  # noqa: BLE001 - each backend fails in its own way
            errors.append(f"{cand}: {exc}")
            continue
        _state.update(variant=cand, mi=mi)
        return mi
    raise RendererUnavailable(
        "no Mitsuba backend could start (" + "; ".join(errors) + "). Install libLLVM >= 16 "
        "(Debian/Ubuntu: 'apt-get install libllvm19') or set DRJIT_LIBLLVM_PATH to such a libLLVM.so; "
        "a CUDA GPU with its driver enables cuda_ad_spectral."
    )


def describe() -> str:
    mi = select()
    return f"Mitsuba {mi.__version__}, variant {mi.variant()}, libLLVM {os.environ.get('DRJIT_LIBLLVM_PATH', '-')}"
