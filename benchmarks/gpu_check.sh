#!/usr/bin/env bash
# The GPU check, for a machine with an NVIDIA GPU (camsim then selects cuda_ad_spectral): the tests marked `gpu`
# (everything that renders through the camera plugin: distortion Newton steps, motion quaternions, chromatic
# aberration, the wavelength estimator) on CUDA, the main job on CUDA with its time and peak memory, and the
# camera-plugin benchmark on CUDA and on the CPU (CAMSIM_NO_CUDA=1), printing Mrays/s of each and their ratio.
# Uses .venv as ./setup.sh made it (copy it along where the machine has no network).
#     benchmarks/gpu_check.sh
set -euo pipefail
cd "$(dirname "$0")/.."
py=.venv/bin/python
[ -x "$py" ] || { echo "gpu_check: no .venv; run ./setup.sh first" >&2; exit 2; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
"$py" -c "from camsim.renderer import variant; mi = variant.select(); print(variant.describe());
assert mi.variant() == 'cuda_ad_spectral', 'gpu_check: camsim did not select the CUDA variant'"
echo "== tests marked gpu, on CUDA"
"$py" -m pytest -q -m gpu -p no:cacheprovider
echo "== main job on CUDA"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
job=(.venv/bin/camsim run scenes/calibration_checkerboard.yaml --out "$tmp/run" --quiet)
if [ -x /usr/bin/time ]; then /usr/bin/time -f "wall %e s, peak RSS %M KiB" "${job[@]}" | tail -3
else time "${job[@]}" | tail -3; fi
echo "== camera plugin throughput: CUDA, then CPU"
gpu=$("$py" benchmarks/camera_plugin.py --repeats 5 | tee /dev/stderr | awk '/camsim_camera/ {print $(NF-1)}')
cpu=$(CAMSIM_NO_CUDA=1 "$py" benchmarks/camera_plugin.py --repeats 3 | tee /dev/stderr | awk '/camsim_camera/ {print $(NF-1)}')
echo "camsim_camera: CUDA $gpu Mrays/s, CPU $cpu Mrays/s, ratio $(awk -v g="$gpu" -v c="$cpu" 'BEGIN {printf "%.1f", g / c}')x"
