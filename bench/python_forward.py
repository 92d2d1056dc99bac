#!/usr/bin/env python3
"""Forward pass from Python (sculptor.Model.__call__), timed like bench_forward's BM_Forward.

  PYTHONPATH=build/release/python /usr/bin/python3 bench/python_forward.py MODEL \
      [--batch 1 16 60] [--threads 1 2] [--repetitions 5] [--min-time 0.5] \
      [--out python_forward.json] [--against bench_forward.json] [--cpp build/release/bin/bench_forward]

MODEL is a .npz or paradict.npy (use the file bench_forward gets as SCULPTOR_BENCH_MODEL). The
parameters are drawn as BM_Forward draws them (normal shape and trait, 0.1 x normal rotations).
Each repetition runs the call until min-time has passed; the JSON has Google Benchmark's layout
(one entry per repetition and a median aggregate, real_time in ms), with names
PyForward/batch:B/threads:T/real_time. With --against (bench_forward's --benchmark_out JSON, run
with repetitions), prints Python / C++ median ratios per case.

With --cpp (the bench_forward program), the two run side by side instead: for each case and each
of the repetitions, one bench_forward run of that case (SCULPTOR_BENCH_MODEL=MODEL, the same
min-time) and then one Python repetition, so that both see the same machine load; the ratios of
the medians and of the minimums are printed (the minimum is the less disturbed measure on a
shared machine) and the C++ runs are stored in the JSON as BM_Forward entries.
"""
import subprocess
import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

import sculptor


def params(model, batch, rng):
    return dict(
        betas=rng.normal(size=(batch, model.num_betas)).astype(np.float32),
        trait=rng.normal(size=(batch, model.num_traits)).astype(np.float32),
        global_orient=(0.1 * rng.normal(size=(batch, 3))).astype(np.float32),
        jaw_pose=(0.1 * rng.normal(size=(batch, 3))).astype(np.float32),
    )


def time_case(model, batch, threads, repetitions, min_time):
    args = params(model, batch, np.random.default_rng(1))
    model(**args, threads=threads)  # warm-up, as BM_Forward's first evaluate
    reps = []
    for _ in range(repetitions):
        n, start, cpu_start = 0, time.perf_counter(), time.process_time()
        while True:
            out = model(**args, threads=threads)
            n += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        cpu = time.process_time() - cpu_start
        del out
        reps.append((elapsed / n * 1e3, cpu / n * 1e3, n))
    return reps


def cpp_case(binary, model, batch, threads, min_time):
    """One bench_forward run of BM_Forward/batch:B/threads:T: (real ms, cpu ms, iterations)."""
    name = f"BM_Forward/batch:{batch}/threads:{threads}/real_time"
    res = subprocess.run([binary, f"--benchmark_filter=^{name}$", f"--benchmark_min_time={min_time}",
                          "--benchmark_format=json"], check=True, capture_output=True, text=True,
                         env=dict(os.environ, SCULPTOR_BENCH_MODEL=model))
    b = [b for b in json.loads(res.stdout)["benchmarks"] if b["run_name"] == name][0]
    return b["real_time"], b["cpu_time"], b["iterations"]


def side_by_side(a, model):
    benchmarks, rows = [], []
    for threads in a.threads:
        for batch in a.batch:
            cpp, py = [], []
            for _ in range(a.repetitions):
                cpp.append(cpp_case(a.cpp, a.model, batch, threads, a.min_time))
                py.append(time_case(model, batch, threads, 1, a.min_time)[0])
            for tag, reps in (("BM_Forward", cpp), ("PyForward", py)):
                name = f"{tag}/batch:{batch}/threads:{threads}/real_time"
                for i, (ms, cpu, n) in enumerate(reps):
                    benchmarks.append({"name": name, "run_name": name, "run_type": "iteration",
                                       "repetitions": a.repetitions, "repetition_index": i, "iterations": n,
                                       "real_time": ms, "cpu_time": cpu, "time_unit": "ms"})
                benchmarks.append({"name": name + "_median", "run_name": name, "run_type": "aggregate",
                                   "aggregate_name": "median", "repetitions": a.repetitions,
                                   "real_time": statistics.median(r[0] for r in reps),
                                   "cpu_time": statistics.median(r[1] for r in reps), "time_unit": "ms"})
            c_med, p_med = statistics.median(r[0] for r in cpp), statistics.median(r[0] for r in py)
            c_min, p_min = min(r[0] for r in cpp), min(r[0] for r in py)
            rows.append(f"batch {batch:>2} threads {threads:<6}{c_med:>10.3f}{p_med:>11.3f}{p_med / c_med:>8.3f}"
                        f"{c_min:>10.3f}{p_min:>10.3f}{p_min / c_min:>8.3f}")
    print(f"{'case':<22}{'C++ med':>10}{'Py med':>11}{'ratio':>8}{'C++ min':>10}{'Py min':>10}{'ratio':>8}",
          file=sys.stderr)
    for r in rows:
        print(r, file=sys.stderr)
    return benchmarks


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model")
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 16, 60])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repetitions", type=int, default=5)
    ap.add_argument("--min-time", type=float, default=0.5, help="seconds per repetition")
    ap.add_argument("--out", help="JSON output (default: stdout)")
    ap.add_argument("--against", help="bench_forward JSON to compare with (median aggregates)")
    ap.add_argument("--cpp", help="the bench_forward program: run it side by side, case by case")
    a = ap.parse_args()

    model = sculptor.Model(a.model)
    benchmarks = side_by_side(a, model) if a.cpp else []
    medians = {}
    for threads in (a.threads if not a.cpp else []):
        for batch in a.batch:
            name = f"PyForward/batch:{batch}/threads:{threads}/real_time"
            reps = time_case(model, batch, threads, a.repetitions, a.min_time)
            for i, (ms, cpu, n) in enumerate(reps):
                benchmarks.append({"name": name, "run_name": name, "run_type": "iteration",
                                   "repetitions": a.repetitions, "repetition_index": i, "iterations": n,
                                   "real_time": ms, "cpu_time": cpu, "time_unit": "ms"})
            med = statistics.median(ms for ms, _, _ in reps)
            med_cpu = statistics.median(cpu for _, cpu, _ in reps)
            medians[(batch, threads)] = (med, med_cpu)
            benchmarks.append({"name": name + "_median", "run_name": name, "run_type": "aggregate",
                               "aggregate_name": "median", "repetitions": a.repetitions,
                               "real_time": med, "cpu_time": med_cpu, "time_unit": "ms",
                               "vertices": model.num_vertices})
    report = {"context": {"date": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "host_name": platform.node(),
                          "executable": sys.executable, "num_cpus": os.cpu_count(),
                          "python": platform.python_version(), "numpy": np.__version__,
                          "sculptor": sculptor.__version__, "model": a.model},
              "benchmarks": benchmarks}
    text = json.dumps(report, indent=2)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")
    else:
        print(text)

    if a.against:
        with open(a.against) as f:
            cpp = {b["run_name"]: b for b in json.load(f)["benchmarks"] if b.get("aggregate_name") == "median"}
        # CPU time: Google Benchmark's is the main thread's, ours the process's, so they compare
        # only with one thread (where they are the less noisy measure on a loaded machine).
        print(f"{'case':<22}{'C++ ms':>10}{'Python ms':>12}{'ratio':>8}{'C++ cpu':>10}{'Py cpu':>9}{'ratio':>8}",
              file=sys.stderr)
        for (batch, threads), (med, med_cpu) in medians.items():
            ref = cpp.get(f"BM_Forward/batch:{batch}/threads:{threads}/real_time")
            if ref is None:
                continue
            line = f"batch {batch:>2} threads {threads:<6}{ref['real_time']:>10.3f}{med:>12.3f}{med / ref['real_time']:>8.3f}"
            if threads == 1:
                line += f"{ref['cpu_time']:>10.3f}{med_cpu:>9.3f}{med_cpu / ref['cpu_time']:>8.3f}"
            print(line, file=sys.stderr)


if __name__ == "__main__":
    main()
