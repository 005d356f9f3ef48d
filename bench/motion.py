"""Motion planning benchmark: the fast planner (Ruckig's jerk-limited profiles, the stages
blended under the corridor check on the plan and on the profile law's prediction) against
today's staged planner (SPEC 5.3's trapezoids in turn), on the same seeded moves, in one run.

    python bench/motion.py [--moves 300] [--seed 0] [--json OUT]

Large moves: both ends uniform inside the joint limits. Short moves: a second end within
0.15 rad (15 mm for the extension) of the first, as the approach and the side looks are.
The map's candidates: the aware planner's transit (every blend at four extensions, unjudged),
without the map's sweep, which is the canopy planner's own cost (bench/harvest.py).
Reported per planner: the median and 90th percentile of the time to plan one move from Python
(each move planned 5 times, the fastest kept), and the median planned duration of the move.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from clasp_cli.harvest.arm_moves import swing_extensions
from clasp_cli.planning.fast_motion import Limits, fast_move, fast_moves, jerk_limited
from clasp_cli.planning.motion import staged_move, straight_move
from clasp_cli.robot import load_robot

REPEATS = 5


def timed(plan, a, b) -> tuple[float, float]:
    """(fastest of REPEATS times to plan a -> b in s, the planned move's duration in s)."""
    best, traj = np.inf, None
    for _ in range(REPEATS):
        t = time.perf_counter()
        traj = plan(a, b)
        best = min(best, time.perf_counter() - t)
    return best, traj.duration


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--moves", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    robot = load_robot()
    lo, hi = robot.limits
    lim = Limits.of(robot.model)
    rng = np.random.default_rng(args.seed)
    step = np.array([0.15, 0.15, 0.015, 0.15, 0.15, 0.15])
    large = [(rng.uniform(lo, hi), rng.uniform(lo, hi)) for _ in range(args.moves)]
    short = []
    for _ in range(args.moves):
        a = rng.uniform(lo, hi)
        short.append((a, np.clip(a + rng.uniform(-step, step), lo, hi)))

    def map_candidates(a, b):
        """The aware transit's candidates before the map judges them (harvest/arm_moves.py):
        every blend and the stages in turn at each extension the swing is tried at; the
        quickest returned."""
        moves = [m for r in swing_extensions(a, b, lo[2]) for m in fast_moves(robot, a, b, lim, r)]
        return min((m.trajectory for m in moves), key=lambda t: t.duration)

    planners = {
        "large, staged (SPEC 5.3 trapezoids)": (large, lambda a, b: staged_move(a, b, lim.v, lim.a, lo, hi)),
        "large, fast (Ruckig, blended, checked)": (large, lambda a, b: fast_move(robot, a, b, lim).trajectory),
        "large, fast: the map's candidates": (large, map_candidates),
        "short, straight trapezoid": (short, lambda a, b: straight_move(a, b, lim.v, lim.a)),
        "short, Ruckig jerk-limited": (short, lambda a, b: jerk_limited(a, b, lim, lo, hi)),
    }
    overlaps = [fast_move(robot, a, b, lim).overlap for a, b in large]
    out = {"moves": args.moves, "seed": args.seed, "blended_share": float(np.mean(np.array(overlaps) > 0))}
    print(f"{args.moves} moves each, seed {args.seed}; {out['blended_share']:.0%} of the large fast moves blended")
    print(f"{'planner':42s} {'plan median':>12s} {'plan p90':>10s} {'move median':>12s}")
    for name, (moves, plan) in planners.items():
        cost, duration = np.array([timed(plan, a, b) for a, b in moves]).T
        row = {
            "plan_ms_median": float(np.median(cost) * 1e3),
            "plan_ms_p90": float(np.percentile(cost, 90) * 1e3),
            "move_s_median": float(np.median(duration)),
        }
        out[name] = row
        print(f"{name:42s} {row['plan_ms_median']:9.3f} ms {row['plan_ms_p90']:7.3f} ms {row['move_s_median']:10.2f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
