"""Scan poses for candidate regions (SPEC 2.2): which the arm can take, why not the others,
and in what order to visit them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..robot import Robot
from ..robot.targets import SCAN_STANDOFF_M, natural_roll, scan_target

STRICT_M, RELAXED_M = 0.005, 0.015  # SPEC 2.2: within 5 mm, relaxed to 15 mm if nothing meets 5 mm
# Moving the shoulder (azimuth, elevation: steppers) costs more than the wrist: joint-space
# distance weights for ordering.
MOTION_WEIGHTS = np.array([3.0, 3.0, 1.0, 0.5, 0.5, 0.5])
# A scan needs the camera facing the region, not SPEC 2.1's straight prismatic insertion (that
# is for the harvest approach): pose mode, at the arm's natural roll or turned from it (the
# roll only turns the image): these offsets from its natural roll.
SCAN_ROLL_OFFSETS_RAD = np.radians([0.0, 20.0, -20.0])


@dataclass(frozen=True)
class ScanPose:
    candidate: int
    q: np.ndarray
    position_error_m: float
    approach_error_rad: float  # angle between the tool's z_T and the required approach


@dataclass(frozen=True)
class Rejection:
    candidate: int
    reason: str


def plan_scans(
    robot: Robot, regions: list[np.ndarray], q_current: np.ndarray, standoff_m: float = SCAN_STANDOFF_M
) -> tuple[list[ScanPose], list[Rejection], float]:
    """Feasible scan poses in visiting order, the rejected regions with reasons, and the
    position tolerance that applied (5 mm, or 15 mm when no region met 5 mm). Beyond SPEC
    2.2, a region the TCP itself cannot reach (within 15 mm, approaching horizontally) is
    rejected too: its scan would lead to no grasp.

    What a scan needs of the orientation is the approach: the camera must face the region
    (a sideways approach would push branches), while the roll about z_T only turns the image.
    Where no roll reaches the pose exactly, the region is judged on the best attempt: z_T
    within SPEC 2.1's eps_R (10 deg) of the required approach."""
    approach_tol = robot.model.ik.orientation_rad
    rolls = natural_roll(robot) + SCAN_ROLL_OFFSETS_RAD
    solved = []
    for k, p in enumerate(regions):
        attempts = []
        for roll in rolls:
            target = scan_target(p, standoff_m, roll)
            res = robot.ik(target, q0=q_current, mode="pose")  # exact, or its best attempt in the limits
            z = robot.fk(res.q)[:3, 2]
            attempts.append(
                (res.position_error_m > RELAXED_M, float(np.arccos(np.clip(np.dot(z, target[:3, 2]), -1, 1))), res)
            )
        _, err, res = min(attempts, key=lambda a: (a[0], a[1]))  # in reach first, then the closest approach
        solved.append((k, res, err))
    meets = [res.position_error_m <= STRICT_M and err <= approach_tol for _, res, err in solved]
    tolerance = STRICT_M if any(meets) else RELAXED_M
    feasible, rejected = [], []
    for k, res, err in solved:
        if res.position_error_m > tolerance:
            reason = res.reason if not res.success else "not reached"
            rejected.append(Rejection(k, f"{reason} ({res.position_error_m * 1000:.0f} mm off)"))
        elif err > approach_tol:
            rejected.append(Rejection(k, f"approach orientation not reachable (z_T {np.degrees(err):.0f} deg off)"))
        else:
            harvest = robot.ik(scan_target(regions[k], 0.0, rolls[0]), q0=res.q, mode="task")
            if harvest.position_error_m > RELAXED_M:
                # Scannable, but the gripper could not get there: not worth the visit.
                rejected.append(
                    Rejection(k, f"region beyond the harvest reach ({harvest.position_error_m * 1000:.0f} mm off)")
                )
            else:
                feasible.append(ScanPose(k, np.array(res.q), res.position_error_m, err))
    return order_greedy(feasible, q_current), rejected, tolerance


def order_greedy(scans: list[ScanPose], q_start: np.ndarray) -> list[ScanPose]:
    """Nearest next (weighted joint-space distance) from q_start: short arm motion."""
    left, out, q = list(scans), [], np.asarray(q_start, float)
    while left:
        nxt = min(left, key=lambda s: float(np.sum(MOTION_WEIGHTS * np.abs(s.q - q))))
        out.append(nxt)
        left.remove(nxt)
        q = nxt.q
    return out
