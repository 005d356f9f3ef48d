"""Dexterity benchmark: the native map against a straightforward numpy implementation of the
same definition, in one run.

    python bench/dexterity.py [--coarse-grid-mm 100] [--json OUT]

1. The full default map (25 mm grid, 4000 directions, 1.5 deg wrist step) with the native
   core on both cores: wall time, and the summary numbers it gives.
2. On a coarse grid, at the same resolution per cell (directions, wrist step): the native
   core and the numpy version, per reachable cell, and the largest rho difference between
   them (they implement one definition, so it should be ~0).

The numpy version vectorises everything a plain implementation would: the closed-form
shoulder over the wrist grid, FK, and the sign-change test on every grid edge for every
direction (in chunks); it has no per-block pruning.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from clasp_cli import _native
from clasp_cli.robot import load_robot
from clasp_cli.robot.dexterity import DexteritySettings, compute_map, summarise


def dh(theta, d, a, alpha):
    """Stacked DH transforms for arrays theta, d (same shape)."""
    theta, d = np.broadcast_arrays(np.asarray(theta, float), np.asarray(d, float))
    ct, st, ca, sa = np.cos(theta), np.sin(theta), math.cos(alpha), math.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


def link(j, q):
    if j.type == "revolute":
        return dh(j.theta + j.sign * q, j.d, j.a, j.alpha)
    return dh(np.full_like(q, j.theta), j.d + j.sign * q, j.a, j.alpha)


class NumpyDexterity:
    def __init__(self, robot, settings: DexteritySettings):
        self.J = robot.model.joints
        lo, hi = robot.limits
        self.lo, self.hi = lo, hi

        def axis(k):
            n = 1 if hi[k] - lo[k] < 1e-12 else int(math.ceil((hi[k] - lo[k]) / settings.wrist_step_rad)) + 1
            return np.linspace(lo[k], hi[k], n)

        self.q4, self.q5 = axis(3), axis(4)
        Q4, Q5 = np.meshgrid(self.q4, self.q5, indexing="ij")
        self.Q4, self.Q5 = Q4.ravel(), Q5.ravel()
        self.q6 = float(np.clip(0.0, lo[5], hi[5]))
        a0, a1 = sorted((self.J[5].sign * (lo[5] - self.q6), self.J[5].sign * (hi[5] - self.q6)))
        self.spin = (a0, a1, a1 - a0 >= math.pi)
        self.dirs = _native.fibonacci_hemisphere(settings.directions)
        # The wrist part does not depend on the position: TCP in frame 3 and R_3T.
        W = link(self.J[3], self.Q4) @ link(self.J[4], self.Q5) @ link(self.J[5], np.full_like(self.Q4, self.q6))
        self.W = W

    def branches(self, P):
        """Per closed-form branch: feasible (M,), z, x0, y0 (M, 3)."""
        J1, J2, J3 = self.J[:3]
        w = self.W[:, :3, 3]

        def Rx(a):
            return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])

        def Rz(a):
            return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])

        v = (Rz(J3.theta) @ (np.array([J3.a, 0, 0])[:, None] + Rx(J3.alpha) @ w.T)).T
        c = np.array([J2.a, 0, J2.d]) + v @ Rx(J2.alpha).T
        b = Rx(J2.alpha)[:, 2]
        t = np.asarray(P) - np.array([0, 0, J1.d])
        cb = c @ b
        disc = cb**2 - np.sum(c**2, axis=1) + t @ t
        out = []
        for sd in (1, -1):
            d = -cb + sd * np.sqrt(np.maximum(disc, 0))
            m = c + d[:, None] * b
            A, B = math.sin(J1.alpha) * m[:, 0], math.sin(J1.alpha) * m[:, 1]
            C = t[2] - math.cos(J1.alpha) * m[:, 2]
            rho = np.hypot(A, B)
            ok0 = (disc >= 0) & (rho > 1e-12) & (np.abs(C) <= rho)
            phi = np.arctan2(A, B)
            delta = np.arccos(np.clip(C / np.where(rho > 0, rho, 1), -1, 1))
            for s2 in (1, -1):
                th2 = phi + s2 * delta
                q2 = (th2 - J2.theta) / J2.sign
                mid = 0.5 * (self.lo[1] + self.hi[1])
                q2 = mid + np.remainder(q2 - mid + math.pi, 2 * math.pi) - math.pi
                q3 = (d - J3.d) / J3.sign
                feas = ok0 & (q2 >= self.lo[1]) & (q2 <= self.hi[1]) & (q3 >= self.lo[2]) & (q3 <= self.hi[2])
                # azimuth: turn the arm plane onto P
                n = (Rx(J1.alpha) @ np.einsum("kij,kj->ki", np.stack([Rz(x) for x in th2]), m).T).T
                th1 = math.atan2(t[1], t[0]) - np.arctan2(n[:, 1], n[:, 0])
                T = link(J1, (th1 - J1.theta) / J1.sign) @ link(J2, q2) @ link(J3, q3) @ self.W
                out.append((feas, T[:, :3, 2], T[:, :3, 0], T[:, :3, 1]))
        return out

    def rho(self, P, chunk=400):
        branches = self.branches(P)
        if not any(f.any() for f, *_ in branches):
            return False, 0.0
        n4, n5 = len(self.q4), len(self.q5)
        idx = np.arange(n4 * n5).reshape(n4, n5)
        edges = np.concatenate(
            [
                np.column_stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()]),
                np.column_stack([idx[:-1, :].ravel(), idx[1:, :].ravel()]),
            ]
        )
        a_min, a_max, full = self.spin
        hit = np.zeros(len(self.dirs), bool)
        for feas, z, x0, y0 in branches:
            e = edges[feas[edges[:, 0]] & feas[edges[:, 1]]]
            if len(e) == 0:
                continue
            for k in range(0, len(self.dirs), chunk):
                S = self.dirs[k : k + chunk]
                H = z @ S.T
                ha, hb = H[e[:, 0]], H[e[:, 1]]
                cross = (ha * hb <= 0) & ~((ha == 0) & (hb == 0))
                with np.errstate(invalid="ignore", divide="ignore"):
                    t = np.where(cross, ha / (ha - hb), 0.0)
                X, Y = x0 @ S.T, y0 @ S.T
                alpha = X[e[:, 0]] + t * (X[e[:, 1]] - X[e[:, 0]])
                beta = Y[e[:, 0]] + t * (Y[e[:, 1]] - Y[e[:, 0]])
                a = np.arctan2(-alpha, beta)
                spin_ok = full | (np.floor((a_max - a) / math.pi) >= np.ceil((a_min - a) / math.pi))
                hit[k : k + chunk] |= (cross & spin_ok).any(axis=0)
        return True, float(hit.mean())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--coarse-grid-mm", type=float, default=100.0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    robot = load_robot()
    settings = DexteritySettings()

    t0 = time.perf_counter()
    m = compute_map(robot, settings)
    full_s = time.perf_counter() - t0
    summary = summarise(robot, m)

    coarse = DexteritySettings(grid_m=args.coarse_grid_mm / 1000)
    cm = compute_map(robot, coarse)  # only to pick the coarse grid's reachable cells
    RR, ZZ = cm.positions()
    cells = np.column_stack([RR[cm.reachable], ZZ[cm.reachable]])
    t0 = time.perf_counter()
    _, rho_native = _native.dexterity_cells(
        robot.chain, cells, _native.fibonacci_hemisphere(settings.directions), settings.native()
    )
    native_s = time.perf_counter() - t0
    numpy_impl = NumpyDexterity(robot, settings)
    t0 = time.perf_counter()
    rho_numpy = np.array([numpy_impl.rho(np.array([r, 0.0, z]))[1] for r, z in cells])
    numpy_s = time.perf_counter() - t0

    result = {
        "full_map_seconds": full_s,
        "full_map_cells_reachable": summary["cells_reachable"],
        "summary": summary,
        "coarse_grid_mm": args.coarse_grid_mm,
        "coarse_cells": int(len(cells)),
        "native_ms_per_cell": native_s / len(cells) * 1e3,
        "numpy_ms_per_cell": numpy_s / len(cells) * 1e3,
        "speedup": numpy_s / native_s,
        "max_rho_difference": float(np.max(np.abs(rho_native - rho_numpy))),
    }
    print(
        f"full default map (25 mm, 4000 directions, 1.5 deg): {full_s:.2f} s, "
        f"{summary['cells_reachable']} reachable cells"
    )
    print(f"coarse grid {args.coarse_grid_mm:g} mm, {len(cells)} reachable cells, same resolution per cell:")
    print(
        f"  native (2 threads) {result['native_ms_per_cell']:.2f} ms/cell, "
        f"numpy {result['numpy_ms_per_cell']:.1f} ms/cell,"
        f" speed-up x{result['speedup']:.0f}; max |rho difference| {result['max_rho_difference']:.2e}"
    )
    print("summary:", json.dumps({k: v for k, v in summary.items() if k != "regions"}, indent=None))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
