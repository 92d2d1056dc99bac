#!/usr/bin/env python3
"""Independent numpy reference of the official SCULPTOR forward layer (float64).

  official_forward.py MODEL.npy PARAMS.json OUT.npz

Implements exactly the formula of the official layer (see DESIGN.md §2 and issue 2):
beta = [trait, shape]; T = T + sum beta_k dir_k; J = J_reg T; pose feature (R1 - I) row-major;
T_p = T + feature @ pose_dir; chain G0 = [R0|J0], G1 = G0 [R1 | J1 - J0 + jaw_trans];
A_j = G_j - [0 | G_j (J_j, 0)]; v' = sum_j W[v,j] A_j (T_p, 1); then + transl (ours only).
Rodrigues uses the exact small-angle limit (identity at 0) instead of the official
||r + 1e-8|| (NaN at r = -1e-8 (1,1,1)).
"""
import json
import sys
import numpy as np


def rodrigues(r):
    r = np.asarray(r, dtype=np.float64)
    angle = np.linalg.norm(r)
    K = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    if angle < 1e-6:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(angle) / angle * K + (1 - np.cos(angle)) / angle**2 * K @ K


def forward(model, p):
    skull_dir = np.vstack([model["skull_div"], model["skull_shape"]]).astype(np.float64)
    face_dir = np.vstack([model["face_div"], model["face_shape"]]).astype(np.float64)
    dirs = np.concatenate([skull_dir, face_dir], axis=1)  # [N, V, 3]
    n_trait, n_shape = model["skull_div"].shape[0], model["skull_shape"].shape[0]
    template = np.vstack([model["template_skull"], model["template_face"]]).astype(np.float64)

    def vec(key, n):
        v = np.zeros(n)
        given = np.asarray(p.get(key, []), dtype=np.float64)
        v[: len(given)] = given
        return v

    beta = np.concatenate([vec("trait", n_trait), vec("shape", n_shape)])
    T = template + np.einsum("n,nvd->vd", beta, dirs)
    J = model["J_reg"].astype(np.float64) @ T
    R0, R1 = rodrigues(vec("global_rot", 3)), rodrigues(vec("jaw_rot", 3))
    feature = (R1 - np.eye(3)).reshape(-1)
    Tp = T + (feature @ model["pose_dir"].astype(np.float64)).reshape(-1, 3)

    def h(R, t):
        G = np.eye(4)
        G[:3, :3], G[:3, 3] = R, t
        return G

    G0 = h(R0, J[0])
    G1 = G0 @ h(R1, J[1] - J[0] + vec("jaw_trans", 3))
    A = []
    for G, Jj in ((G0, J[0]), (G1, J[1])):
        A_j = G.copy()
        A_j[:3, 3] -= G[:3, :3] @ Jj
        A.append(A_j)
    W = model["lbs_weights"].astype(np.float64)
    Th = np.hstack([Tp, np.ones((len(Tp), 1))])
    out = sum(W[:, j : j + 1] * (Th @ A[j].T) for j in range(2))[:, :3]
    transl = vec("transl", 3)
    joints = np.stack([G0[:3, 3], G1[:3, 3]]) + transl
    return out + transl, joints


def main():
    model = np.load(sys.argv[1], allow_pickle=True).item()
    with open(sys.argv[2]) as f:
        params = json.load(f)
    if isinstance(params, dict):
        params = [params]
    results = [forward(model, p) for p in params]
    np.savez(sys.argv[3], vertices=np.stack([r[0] for r in results]),
             joints=np.stack([r[1] for r in results]))


if __name__ == "__main__":
    main()
