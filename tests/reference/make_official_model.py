#!/usr/bin/env python3
"""Writes a random model file in the layout of the official SCULPTOR release (paradict.npy).

The real file cannot be redistributed; this fixture has the same keys, shapes and semantics
(skull = mandible + maxilla, then face; 'skull_div'/'face_div' trait directions stacked before
'skull_shape'/'face_shape' in the official layer; J_reg [2,V]; pose_dir [9,3V];
lbs_weights [V,2]; parents [-1, 0]) and smooth, plausible geometry so its meshes can be looked at.

  make_official_model.py OUT.npy [--size full|small] [--seed S]

full: 9476 mandible + 17575 maxilla = 27051 skull, 10710 face vertices, 50 shape + 10 trait.
"""
import argparse
import numpy as np

SIZES = {
    # name: (mandible grid, maxilla grid, face grid, n_shape, n_trait)
    "full": ((92, 103), (95, 185), (102, 105), 50, 10),
    "small": ((10, 12), (12, 14), (14, 15), 6, 3),
}


def grid_faces(rows, cols, offset=0):
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (i * cols + j).ravel() + offset
    b, c, d = a + 1, a + cols, a + cols + 1
    return np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)]).astype(np.int64)


def surface(kind, rows, cols):
    u, v = np.meshgrid(np.linspace(0, 1, rows), np.linspace(0, 1, cols), indexing="ij")
    if kind == "mandible":  # a horseshoe arch opening backwards, below the maxilla
        ang = np.pi * (0.1 + 0.8 * u)
        r = 45 + 4 * np.cos(2 * np.pi * v)
        x, z = r * np.cos(ang), r * np.sin(ang) - 20
        y = -45 + 12 * np.sin(2 * np.pi * v)
    elif kind == "maxilla":  # a dome above the mandible
        ang = np.pi * u
        x = 50 * np.cos(ang) * (0.6 + 0.4 * v)
        z = 55 * np.sin(ang) * (0.6 + 0.4 * v) - 25
        y = -20 + 40 * v
    else:  # face: a half ellipsoid shell in front of the bones
        th, ph = np.pi * (0.05 + 0.9 * u), np.pi * (0.1 + 0.8 * v)
        x, y, z = 75 * np.cos(ph), -90 * np.cos(th) + 5, 95 * np.sin(th) * np.sin(ph) - 30
    return np.stack([x, y, z], -1).reshape(-1, 3)


def smooth_dirs(rng, verts, n, amplitude):
    """n smooth random displacement fields over verts, [n, V, 3]."""
    out = np.empty((n, len(verts), 3))
    for k in range(n):
        freq = rng.normal(size=(3, 3)) / 60.0
        phase = rng.uniform(0, 2 * np.pi, size=3)
        out[k] = amplitude * np.sin(verts @ freq + phase) / (1 + 0.3 * k)
    return out


def make(size, seed):
    rng = np.random.default_rng(seed)
    (mr, mc), (xr, xc), (fr, fc), n_shape, n_trait = SIZES[size]
    mand, maxi, face = surface("mandible", mr, mc), surface("maxilla", xr, xc), surface("face", fr, fc)
    skull = np.concatenate([mand, maxi])
    Vm, Vs, Vf = len(mand), len(skull), len(face)
    V = Vs + Vf
    allv = np.concatenate([skull, face])
    skull_faces = np.concatenate([grid_faces(mr, mc), grid_faces(xr, xc, Vm)])
    face_faces = grid_faces(fr, fc)

    dirs = smooth_dirs(rng, allv, n_shape + n_trait, 3.0)
    weights = np.zeros((V, 2))
    weights[:Vm, 1] = 1
    weights[Vm:Vs, 0] = 1
    t = np.clip((-face[:, 1] - 10) / 40, 0, 1)  # lower face follows the jaw
    weights[Vs:, 1] = t
    weights[Vs:, 0] = 1 - t
    # Condyles: the two ends of the mandible arch; root = jaw = their midpoint, as the paper.
    left = np.arange(0, mc * 2)
    right = np.arange(Vm - mc * 2, Vm)
    J = np.zeros((2, V))
    for row in range(2):
        J[row, left] = 0.5 / len(left)
        J[row, right] = 0.5 / len(right)
    pose_dir = 0.5 * rng.normal(size=(9, 3 * V)) * np.repeat(weights[:, 1], 3)[None, :]
    f32 = np.float32
    return {
        "template_skull": skull.astype(f32),
        "template_face": face.astype(f32),
        "skullmesh_face": skull_faces,
        "facialmesh_face": face_faces,
        "skull_div": dirs[n_shape:, :Vs].astype(f32),
        "face_div": dirs[n_shape:, Vs:].astype(f32),
        "skull_shape": dirs[:n_shape, :Vs].astype(f32),
        "face_shape": dirs[:n_shape, Vs:].astype(f32),
        "J_reg": J.astype(f32),
        "pose_dir": pose_dir.astype(f32),
        "lbs_weights": weights.astype(f32),
        "parents": np.array([-1, 0], dtype=np.int64),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--size", choices=SIZES, default="full")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    np.save(args.out, make(args.size, args.seed), allow_pickle=True)


if __name__ == "__main__":
    main()
