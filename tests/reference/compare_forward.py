#!/usr/bin/env python3
"""CTest driver: random official-layout model -> `sculptor forward` vs the numpy reference.

  compare_forward.py SCULPTOR_BIN WORKDIR --size small|full [--tolerance 5e-4]

Exits non-zero if any vertex differs by more than the tolerance (mm, max abs) or if any
output is non-finite. Parameters: random with |rotation| up to 0.5 rad, zero, and the
official layer's NaN case r = (-1e-8, -1e-8, -1e-8).
"""
import argparse
import json
import os
import subprocess
import sys

try:
    import numpy as np
except ImportError:
    print("skipped: this Python has no numpy (install Debian's python3-numpy)")
    sys.exit(77)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import make_official_model  # noqa: E402
import official_forward  # noqa: E402


def random_rot(rng, max_angle):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return (axis * rng.uniform(0, max_angle)).tolist()


def make_params(rng, n_shape, n_trait):
    params = [{}]  # all zero
    nan_case = [-1e-8, -1e-8, -1e-8]
    params.append({"global_rot": nan_case, "jaw_rot": nan_case})
    params.append({"shape": [1.0], "trait": [-1.0, 0.5]})  # short vectors are zero-padded
    for _ in range(8):
        params.append({
            "shape": rng.normal(size=n_shape).tolist(),
            "trait": rng.normal(size=n_trait).tolist(),
            "global_rot": random_rot(rng, 0.5),
            "jaw_rot": random_rot(rng, 0.5),
            "jaw_trans": rng.normal(scale=2.0, size=3).tolist(),
            "transl": rng.normal(scale=10.0, size=3).tolist(),
        })
    return params


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sculptor")
    ap.add_argument("workdir")
    ap.add_argument("--size", default="small")
    ap.add_argument("--tolerance", type=float, default=5e-4)
    args = ap.parse_args()
    os.makedirs(args.workdir, exist_ok=True)
    model_path = os.path.join(args.workdir, f"paradict_{args.size}.npy")
    model = make_official_model.make(args.size, seed=7)
    np.save(model_path, model, allow_pickle=True)
    rng = np.random.default_rng(11)
    params = make_params(rng, model["skull_shape"].shape[0], model["skull_div"].shape[0])
    params_path = os.path.join(args.workdir, "params.json")
    with open(params_path, "w") as f:
        json.dump(params, f)
    out_path = os.path.join(args.workdir, "ours.npz")
    subprocess.run([args.sculptor, "forward", "--model", model_path, "--params", params_path,
                    "-o", out_path, "--quiet"], check=True)
    ours = np.load(out_path)
    worst = 0.0
    for b, p in enumerate(params):
        ref_v, ref_j = official_forward.forward(model, p)
        v, j = ours["vertices"][b].astype(np.float64), ours["joints"][b].astype(np.float64)
        if not (np.isfinite(v).all() and np.isfinite(j).all()):
            print(f"params[{b}]: non-finite output")
            return 1
        err = max(np.abs(v - ref_v).max(), np.abs(j - ref_j).max())
        worst = max(worst, err)
        print(f"params[{b}]: max abs difference {err:.3e} mm")
    print(f"{args.size}: V={ours['vertices'].shape[1]} worst max abs difference {worst:.3e} mm "
          f"(tolerance {args.tolerance:.1e})")
    return 0 if worst <= args.tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
