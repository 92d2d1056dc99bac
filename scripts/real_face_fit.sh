#!/usr/bin/env bash
# Builds and runs bench/real_face_fit (docs/real-faces.md): the model's face fitted to the real
# faces in ../shared/data (Badin, MediaPipe, MakeHuman), distances both ways in the face region,
# Badin's predicted skull against its real bones; writes out/real_face_fit/report.json and PNGs.
# Usage: scripts/real_face_fit.sh [build_dir=build/release] [real_face_fit args...]
#   e.g. scripts/real_face_fit.sh build/release --model new_model.npz --out out/real_face_fit_new
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build/release}
shift || true
[[ -f $build/CMakeCache.txt ]] || { echo "configure first: cmake --preset release (no $build/CMakeCache.txt)" >&2; exit 1; }
cmake --build "$build" --target real_face_fit
"$build/bin/real_face_fit" --data ../shared/data --out out/real_face_fit "$@"
