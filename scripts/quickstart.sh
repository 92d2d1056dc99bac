#!/usr/bin/env bash
# First command of the README: installs the system packages, builds sculptor (release preset),
# and runs a first real job: it makes a model file in the official SCULPTOR layout
# (tests/reference/make_official_model.py; the real one is not redistributable), evaluates it
# for examples/params.json and writes the meshes to out/quickstart/.
set -euo pipefail
cd "$(dirname "$0")/.."

bash scripts/install-deps.sh
extra=()
if [[ "${CI:-}" == "true" ]]; then extra+=(-DSCULPTOR_WERROR=ON); fi
cmake --preset release "${extra[@]}"
cmake --build --preset release

mkdir -p out/quickstart
/usr/bin/python3 tests/reference/make_official_model.py out/quickstart/paradict.npy --size full
./build/release/bin/sculptor info out/quickstart/paradict.npy
./build/release/bin/sculptor forward --model out/quickstart/paradict.npy \
  --params examples/params.json -o out/quickstart/forward.npz \
  --meshes out/quickstart/meshes --format obj
ls out/quickstart/meshes/*
