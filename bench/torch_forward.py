#!/usr/bin/env python3
"""PyTorch CPU evaluation of the official SCULPTOR forward layer, for side-by-side timing.

  torch_forward.py PARADICT.npy --batch 1 16 60 --threads 1 2 [--runs 30] [--check OURS.npz]

It evaluates the formula the way the official layer does: einsum blend shapes over the stacked
[trait, shape] directions, batched Rodrigues, the 4x4 kinematic chain with jaw_offset, and
matmul skinning with per-vertex 4x4 matrices (float32). Prints one JSON object per line:
{"batch": B, "threads": T, "median_ms": ...}.
"""
import argparse
import json
import statistics
import sys
import time

import numpy as np
import torch


def batch_rodrigues(rot_vecs):
    # As the official layer (SMPL-X style), including its ||r + 1e-8|| angle.
    angle = torch.norm(rot_vecs + 1e-8, dim=1, keepdim=True)
    rot_dir = rot_vecs / angle
    cos = torch.unsqueeze(torch.cos(angle), dim=1)
    sin = torch.unsqueeze(torch.sin(angle), dim=1)
    rx, ry, rz = torch.split(rot_dir, 1, dim=1)
    zeros = torch.zeros((rot_vecs.shape[0], 1), dtype=rot_vecs.dtype)
    K = torch.cat([zeros, -rz, ry, rz, zeros, -rx, -ry, rx, zeros], dim=1).view(-1, 3, 3)
    ident = torch.eye(3, dtype=rot_vecs.dtype).unsqueeze(dim=0)
    return ident + sin * K + (1 - cos) * torch.bmm(K, K)


def transform_mat(R, t):
    return torch.cat([torch.nn.functional.pad(R, [0, 0, 0, 1]),
                      torch.nn.functional.pad(t, [0, 0, 0, 1], value=1)], dim=2)


class OfficialLayer:
    def __init__(self, para):
        f = lambda a: torch.tensor(np.asarray(a), dtype=torch.float32)
        self.template = f(np.vstack([para["template_skull"], para["template_face"]]))
        face_dir = np.vstack([para["face_div"], para["face_shape"]])
        skull_dir = np.vstack([para["skull_div"], para["skull_shape"]])
        shape_dir = np.hstack([skull_dir, face_dir])  # [N, V, 3]
        self.shape_dirs = f(np.transpose(shape_dir, (1, 2, 0))).contiguous()  # [V, 3, N]
        self.parents = torch.tensor(np.asarray(para["parents"]), dtype=torch.long)
        self.J_reg = f(para["J_reg"])
        self.pose_dir = f(para["pose_dir"])
        self.lbs_weights = f(para["lbs_weights"])

    def forward(self, beta, pose, jaw_offset):
        B = beta.shape[0]
        Tpi = self.template + torch.einsum("bl,mkl->bmk", [beta, self.shape_dirs])
        joints = torch.einsum("jV,NVd->Njd", [self.J_reg, Tpi])
        rot_mats = batch_rodrigues(pose.view(-1, 3)).view([B, -1, 3, 3])
        ident = torch.eye(3, dtype=torch.float32)
        pose_feature = (rot_mats[:, 1:, :, :] - ident).view([B, -1])
        pose_offsets = torch.matmul(pose_feature, self.pose_dir).view(B, -1, 3)
        # Kinematic chain with the jaw offset added to the jaw's relative joint.
        rel_joints = joints.clone()
        rel_joints[:, 1:] = rel_joints[:, 1:] - joints[:, self.parents[1:]]
        rel_joints[:, 1] = rel_joints[:, 1] + jaw_offset
        transforms_mat = transform_mat(rot_mats.reshape(-1, 3, 3),
                                       rel_joints.reshape(-1, 3, 1)).reshape(-1, joints.shape[1], 4, 4)
        chain = [transforms_mat[:, 0]]
        for i in range(1, self.parents.shape[0]):
            chain.append(torch.matmul(chain[self.parents[i]], transforms_mat[:, i]))
        transforms = torch.stack(chain, dim=1)
        joints_homogen = torch.nn.functional.pad(joints.unsqueeze(-1), [0, 0, 0, 1])
        A = transforms - torch.nn.functional.pad(torch.matmul(transforms, joints_homogen), [3, 0, 0, 0, 0, 0, 0, 0])
        W = self.lbs_weights.unsqueeze(dim=0).expand([B, -1, -1])
        T = torch.matmul(W, A.view(B, joints.shape[1], 16)).view(B, -1, 4, 4)
        v = Tpi + pose_offsets
        v_homo = torch.cat([v, torch.ones([B, v.shape[1], 1], dtype=torch.float32)], dim=2)
        out = torch.matmul(T, torch.unsqueeze(v_homo, dim=-1))
        return out[:, :, :3, 0]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("paradict")
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 16, 60])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--runs", type=int, default=30)
    args = ap.parse_args()
    para = np.load(args.paradict, allow_pickle=True).item()
    layer = OfficialLayer(para)
    n = layer.shape_dirs.shape[2]
    g = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for threads in args.threads:
            torch.set_num_threads(threads)
            for B in args.batch:
                beta = torch.randn(B, n, generator=g)
                pose = 0.1 * torch.randn(B, 6, generator=g)
                jaw = torch.randn(B, 3, generator=g)
                layer.forward(beta, pose, jaw)
                times = []
                for _ in range(args.runs):
                    t0 = time.perf_counter()
                    layer.forward(beta, pose, jaw)
                    times.append((time.perf_counter() - t0) * 1e3)
                print(json.dumps({"batch": B, "threads": threads, "median_ms": statistics.median(times),
                                  "torch": torch.__version__}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
