"""IK benchmark: this project's native IK (pose and task modes, single and batch) against
scipy's least_squares(method="trf") with SPEC 2.1's residual (the published method) and
Robotics Toolbox for Python's C++ ik_LM, on one seeded set of targets.

    python bench/ik.py [--targets 2000] [--seed 0] [--scipy-targets 100] [--json OUT]

Targets are FK of uniform random joints inside the limits: `full` (all joints) and
`aligned` (wrist roll and pitch at 0, where u(q) = z_T holds and task mode can be exact).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from clasp_cli.robot import load_robot

# ---------------------------------------------------------------------------------------------
# The published method, in numpy: SPEC 2.1's four-block residual solved by scipy trf from the
# same starts as the native task mode, the same selection rule.


class NumpyChain:
    def __init__(self, robot):
        self.rows = robot.model.joints
        self.scales = robot.model.ik

    def frames(self, q):
        T = np.eye(4)
        out = [T]
        for j, v in zip(self.rows, q):
            th = j.theta + j.sign * v if j.type == "revolute" else j.theta
            d = j.d + j.sign * v if j.type == "prismatic" else j.d
            ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(j.alpha), math.sin(j.alpha)
            A = np.array(
                [[ct, -st * ca, st * sa, j.a * ct], [st, ct * ca, -ct * sa, j.a * st], [0, sa, ca, d], [0, 0, 0, 1]]
            )
            T = T @ A
            out.append(T)
        return out

    def residual(self, q, T_d):
        F = self.frames(q)
        T = F[-1]
        s = self.scales
        rp = (T_d[:3, 3] - T[:3, 3]) / s.position_m
        rR = Rotation.from_matrix(T_d[:3, :3].T @ T[:3, :3]).as_rotvec() / s.orientation_rad
        u = self.rows[s.travel_joint].sign * F[s.travel_joint][:3, 2]
        ru = (u - T_d[:3, 2]) / s.travel_axis_rad
        rw = [q[s.straight_wrist_joint] / s.straight_wrist_rad]
        return np.concatenate([rp, rR, ru, rw])


def scipy_task_ik(chain: NumpyChain, robot, T_d, starts):
    lo, hi = robot.limits
    results = []
    for q0 in starts:
        q0 = np.clip(q0, lo + 1e-9, hi - 1e-9)
        sol = least_squares(chain.residual, q0, args=(T_d,), bounds=(lo, hi), method="trf")
        err = np.linalg.norm(robot.fk(sol.x)[:3, 3] - T_d[:3, 3])
        results.append((sol.status > 0, err, float(np.sum(sol.fun**2)), sol.x))
    converged = [r for r in results if r[0]] or results
    best = min(r[1] for r in converged)
    tied = [r for r in converged if r[1] <= best + 1e-4]  # the native rule: ties go to the objective
    return min(tied, key=lambda r: r[2])


# ---------------------------------------------------------------------------------------------


def make_targets(robot, n, seed, family):
    rng = np.random.default_rng(seed)
    lo, hi = robot.limits
    Q = lo + (hi - lo) * rng.random((n, 6))
    if family == "aligned":
        Q[:, 3] = 0.0
        Q[:, 4] = 0.0
    return Q, np.array([robot.fk(q) for q in Q])


def timed_singles(fn, items):
    times, outs = [], []
    for it in items:
        t = time.perf_counter()
        outs.append(fn(it))
        times.append(time.perf_counter() - t)
    return np.array(times), outs


def row(name, family, ok, times_s, note=""):
    return {
        "method": name,
        "family": family,
        "success_pct": 100.0 * float(np.mean(ok)),
        "median_us": float(np.median(times_s) * 1e6),
        "p95_us": float(np.percentile(times_s, 95) * 1e6),
        "note": note,
    }


def bench_family(robot, family, args, out):
    Q, T = make_targets(robot, args.targets, args.seed, family)
    for mode in ("pose", "task"):
        times, res = timed_singles(lambda t, mode=mode: robot.ik(t, mode=mode), T)
        out.append(row(f"clasp {mode}", family, [r.success for r in res], times))
        t0 = time.perf_counter()
        _, ok = robot.ik_batch(T, mode=mode)
        dt = time.perf_counter() - t0
        out.append(
            row(
                f"clasp {mode} batch (2 threads)",
                family,
                ok,
                np.full(len(T), dt / len(T)),
                f"{len(T) / dt:,.0f} solves/s",
            )
        )

    # The published method on a subset (it takes ~0.1 s a target); the native task mode's
    # objective is compared on the same targets.
    chain = NumpyChain(robot)
    sub = T[: args.scipy_targets]
    native_times, native = timed_singles(lambda t: robot.ik(t, mode="task"), sub)
    scipy_times, scipy_res = [], []
    for t in sub:
        starts = task_starts(robot, t)
        t0 = time.perf_counter()
        scipy_res.append(scipy_task_ik(chain, robot, t, starts))
        scipy_times.append(time.perf_counter() - t0)
    tol = robot.ik_options("task")
    ok = [
        r[1] <= tol.position_tolerance
        and np.linalg.norm(Rotation.from_matrix(t[:3, :3].T @ robot.fk(r[3])[:3, :3]).as_rotvec())
        <= tol.orientation_tolerance
        for r, t in zip(scipy_res, sub)
    ]
    no_worse = [n.cost <= s[2] * (1 + 1e-6) + 1e-9 for n, s in zip(native, scipy_res)]
    out.append(
        row(
            "scipy trf (SPEC 2.1 residual)",
            family,
            ok,
            np.array(scipy_times),
            f"{len(sub)} targets; clasp task objective <= scipy's on {100 * np.mean(no_worse):.1f}%, "
            f"speed-up x{np.median(scipy_times) / np.median(native_times):,.0f}",
        )
    )
    bench_rtb(robot, family, Q, T, out)


def task_starts(robot, T):
    """The native task mode's starts, reproduced through the public API for the reference."""
    from clasp_cli import _native

    return _native.task_starts(robot.chain, T, None)


def bench_rtb(robot, family, Q, T, out):
    try:
        import roboticstoolbox as rtb
    except ImportError:
        out.append({"method": "roboticstoolbox ik_LM", "family": family, "note": "not installed"})
        return
    links = []
    for j in robot.model.joints:
        if j.type == "revolute":
            links.append(
                rtb.RevoluteDH(d=j.d, a=j.a, alpha=j.alpha, offset=j.theta, qlim=[j.lower, j.upper], flip=j.sign < 0)
            )
        else:
            links.append(rtb.PrismaticDH(theta=j.theta, a=j.a, alpha=j.alpha, offset=j.d, qlim=[j.lower, j.upper]))
    arm = rtb.DHRobot(links, name="clasp")
    q_check = Q[0]
    assert np.allclose(arm.fkine(q_check).A, robot.fk(q_check), atol=1e-9), "RTB model differs from the robot file"
    lo, hi = robot.limits
    for joint_limits in (True, False):
        times, sols = [], []
        for t in T:
            t0 = time.perf_counter()
            sol = arm.ik_LM(t, ilimit=100, slimit=20, tol=1e-13, joint_limits=joint_limits)
            times.append(time.perf_counter() - t0)
            sols.append(sol)
        # Judged as ours: converged, inside the limits, within 1e-3 mm and 1e-3 deg.
        ok = []
        for t, sol in zip(T, sols):
            q = np.asarray(sol.q)
            inside = np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
            Tq = robot.fk(np.clip(q, lo, hi))
            ang = np.linalg.norm(Rotation.from_matrix(t[:3, :3].T @ Tq[:3, :3]).as_rotvec())
            ok.append(
                bool(sol.success)
                and inside
                and np.linalg.norm(Tq[:3, 3] - t[:3, 3]) <= 1e-6
                and ang <= math.radians(1e-3)
            )
        out.append(
            row(
                "roboticstoolbox ik_LM (C++)",
                family,
                ok,
                np.array(times),
                f"joint_limits={joint_limits}, up to 20 searches",
            )
        )


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--targets", type=int, default=2000)
    ap.add_argument("--scipy-targets", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None, help="Also write the rows as JSON here.")
    args = ap.parse_args()
    robot = load_robot()
    rows = []
    for family in ("full", "aligned"):
        bench_family(robot, family, args, rows)
    print(f"{'method':38s} {'family':8s} {'success %':>9s} {'median us':>10s} {'p95 us':>10s}  note")
    for r in rows:
        if "success_pct" in r:
            print(
                f"{r['method']:38s} {r['family']:8s} {r['success_pct']:9.2f} {r['median_us']:10.1f} "
                f"{r['p95_us']:10.1f}  {r['note']}"
            )
        else:
            print(f"{r['method']:38s} {r['family']:8s} {r['note']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
