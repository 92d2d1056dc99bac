#!/usr/bin/env bash
# Side-by-side speed check of the forward pass (issue: foundation, "Speed").
# On one full-size model of the official layout it runs, in this order and on this machine:
#   1. bench_forward (Google Benchmark, JSON): sculptor's evaluate, batch 1/16/60 x threads 1/2,
#      and a probe that streams as many bytes as the bases;
#   2. bench/torch_forward.py: the official layer's formula in PyTorch (CPU, float32);
#   3. `sculptor bench load` in a fresh process: load time and peak memory of a load;
# then prints the ratios. Needs python3-torch (scripts/install-deps.sh --bench).
# Usage: bench/compare.sh [OUT_DIR]   (default out/bench)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=build/release/bin
out=${1:-out/bench}
mkdir -p "$out"
py=/usr/bin/python3

$py tests/reference/make_official_model.py "$out/paradict.npy" --size full
$bin/sculptor import-official --quiet "$out/paradict.npy" -o "$out/model.npz"
SCULPTOR_BENCH_MODEL="$out/model.npz" $bin/bench_forward --benchmark_repetitions=5 \
  --benchmark_report_aggregates_only=true --benchmark_out="$out/bench_forward.json" \
  --benchmark_out_format=json > "$out/bench_forward.txt"
# This workplace sets OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE for old OpenBLAS builds; they slow a
# current one, so the baseline runs without them (as the machine notes advise for benchmarks).
env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE $py bench/torch_forward.py "$out/paradict.npy" --runs 20 > "$out/torch.jsonl"
$bin/sculptor bench load --model "$out/model.npz" > "$out/load.txt"

$py - "$out" <<'PY'
import json, sys, os
out = sys.argv[1]
gb = json.load(open(os.path.join(out, "bench_forward.json")))
med = {}
for b in gb["benchmarks"]:
    if b.get("aggregate_name") == "median":
        med[b["run_name"]] = b["real_time"]  # ms
torch = {(r["batch"], r["threads"]): r["median_ms"] for r in map(json.loads, open(os.path.join(out, "torch.jsonl")))}
load = dict(line.strip().split("=") for line in open(os.path.join(out, "load.txt")) if "=" in line)
print(f"{'case':<22}{'sculptor ms':>12}{'torch ms':>10}{'torch/ours':>12}{'stream ms':>11}{'ours/stream':>13}")
for threads in (1, 2):
    stream = med[f"BM_StreamBasisBytes/threads:{threads}/real_time"]
    for batch in (1, 16, 60):
        ours = med[f"BM_Forward/batch:{batch}/threads:{threads}/real_time"]
        t = torch[(batch, threads)]
        print(f"batch {batch:>2} threads {threads:<6}{ours:>12.3f}{t:>10.2f}{t / ours:>12.1f}{stream:>11.3f}{ours / stream:>13.2f}")
lm = med.get("BM_LoadModel/iterations:5")
print(f"model load (fresh process): {float(load['load_ms']):.1f} ms; peak memory growth "
      f"{float(load['peak_growth_MB']):.1f} MB for {float(load['array_MB']):.1f} MB of arrays "
      f"(ratio {float(load['peak_ratio']):.3f})")
PY
