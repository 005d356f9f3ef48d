"""Grasp orientation planning (SPEC 5.2).

beta = angle(s, s_proj): the cluster axis out of the gripper's neutral plane (y_T, z_T);
gamma = angle(s_proj, y_T): what remains in that plane. Admissible if
L sin(beta) + W <= g (the cluster fits through the opening), beta = 0 (bands meet opposite
sides symmetrically) and L sin(gamma) + W <= c (the cluster stays on the rolling region).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..robot.model import FINGER_SIDES_X
from .clearance import SweptClearance

# "beta = 0" up to what the arm can set: task-mode IK trades a few degrees of beta against the
# straight-insertion term, and the axis estimate itself is good to about 10 deg.
BETA_TOLERANCE_RAD = np.radians(5.0)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    n = np.linalg.norm(v)
    if n < 1e-12:
        raise InputError("a direction must not be zero")
    return v / n


def misalignment(s, R_base_tool) -> tuple[float, float]:
    """(beta, gamma) of the unoriented cluster axis s in the tool frame R = [x_T y_T z_T]."""
    s_t = np.asarray(R_base_tool).T @ _unit(s)
    s_proj = np.array([0.0, s_t[1], s_t[2]])
    beta = float(np.arcsin(min(1.0, abs(s_t[0]))))
    if np.linalg.norm(s_proj) < 1e-12:
        return beta, float(np.pi / 2)
    gamma = float(np.arccos(min(1.0, abs(s_proj[1]) / np.linalg.norm(s_proj))))
    return beta, gamma


def approach_axis(s, p_cluster, origin=None) -> np.ndarray:
    """z_T normal to the cluster axis, pointing from the robot towards the cluster: the
    direction from `origin` to the cluster with its component along s removed. With no origin,
    the horizontal direction from the base z axis; with the elevation pivot, the direction the
    boom, and so the straight insertion u(q), points at the cluster."""
    s = _unit(s)
    if origin is None:
        radial = np.array([p_cluster[0], p_cluster[1], 0.0])
    else:
        radial = np.asarray(p_cluster, float) - np.asarray(origin, float)
    z = radial - np.dot(radial, s) * s
    if np.linalg.norm(z) < 1e-9:  # the cluster axis points at the robot: any normal facing away
        z = np.cross(s, [0.0, 0.0, 1.0]) if abs(s[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
        z = z if np.dot(z, radial) >= 0 else -z
    return _unit(z)


def roll_aligning(s, z_T) -> np.ndarray:
    """The tool rotation about a given approach z_T that brings s into the neutral plane
    (beta = 0), with y_T as close to s as z_T allows."""
    z = _unit(z_T)
    s = _unit(s)
    y = s - np.dot(s, z) * z
    if np.linalg.norm(y) < 1e-9:
        raise InputError("the cluster axis lies along the approach: no roll aligns the bands with it")
    y = _unit(y)
    return np.column_stack([np.cross(y, z), y, z])


@dataclass(frozen=True)
class Admissibility:
    ok: bool
    reasons: tuple[str, ...]
    beta_rad: float
    gamma_rad: float


def admissible(
    length_m: float, width_m: float, beta_rad: float, gamma_rad: float, opening_m: float, contact_length_m: float
) -> Admissibility:
    reasons = []
    if length_m * np.sin(beta_rad) + width_m > opening_m + 1e-12:
        reasons.append(
            f"does not fit the opening: L sin(beta) + W = "
            f"{(length_m * np.sin(beta_rad) + width_m) * 1000:.1f} mm > g = {opening_m * 1000:.0f} mm"
        )
    if beta_rad > BETA_TOLERANCE_RAD:
        reasons.append(f"out of the neutral plane: beta = {np.degrees(beta_rad):.1f} deg")
    if length_m * np.sin(gamma_rad) + width_m > contact_length_m + 1e-12:
        reasons.append(
            f"leaves the rolling region: L sin(gamma) + W = "
            f"{(length_m * np.sin(gamma_rad) + width_m) * 1000:.1f} mm > c = {contact_length_m * 1000:.0f} mm"
        )
    return Admissibility(not reasons, tuple(reasons), float(beta_rad), float(gamma_rad))


@dataclass(frozen=True)
class GraspPlan:
    ok: bool
    reasons: tuple[str, ...]
    q_harvest: np.ndarray | None  # the harvest pose: the TCP at the cluster centroid
    q_approach: np.ndarray | None  # `standoff_m` back along z_T from it
    T_harvest: np.ndarray  # the tool pose asked for
    admissibility: Admissibility | None  # of the tool orientation the arm actually reaches
    approach: tuple | None = None  # (swing in deg, sign of s, IK mode) of the approach taken

    @property
    def axis_refused(self) -> bool:
        """Reachable, but refused by SPEC 5.2 for the cluster's axis (beta, gamma)."""
        return not self.ok and self.admissibility is not None and self.reasons == self.admissibility.reasons


def grasp_target(s, centroid, origin=None, swing_rad: float = 0.0) -> np.ndarray:
    """The ideal harvest tool pose for a cluster (SPEC 5.2): z_T normal to s towards the
    cluster (turned `swing_rad` about s, which keeps it normal), y_T in the plane of s and
    z_T (beta = 0), the TCP at the centroid."""
    z = approach_axis(s, centroid, origin)
    if swing_rad:
        z = _rotate_about(z, _unit(s), swing_rad)
    T = np.eye(4)
    T[:3, :3] = roll_aligning(s, z)
    T[:3, 3] = centroid
    return T


def _rotate_about(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation of v about a unit axis."""
    return v * np.cos(angle) + np.cross(axis, v) * np.sin(angle) + axis * np.dot(axis, v) * (1 - np.cos(angle))


# Approach directions tried, by how far they turn about s from the boom's line: the first
# (smallest turn) that the arm reaches admissibly wins. Any normal to s is a valid z_T; the
# wrist's +/-30 deg of roll often cannot zero beta on the straight line but can a little aside.
APPROACH_SWINGS_DEG = (0.0, 10.0, -10.0, 20.0, -20.0, 30.0, -30.0)
MIN_CLEARANCE_GAIN = 4.0  # occupied voxels' worth (planning/clearance.py's cost) an approach must save


def plan_grasp(
    robot,
    centroid,
    s,
    length_m: float,
    width_m: float,
    q_from: np.ndarray,
    standoff_m: float,
    clearance: SweptClearance | None = None,
    exclude: frozenset = frozenset(),
) -> GraspPlan:
    """Harvest and approach configurations for a cluster by task-mode IK (SPEC 2.1), judged by
    SPEC 5.2 on the orientation reached. Cluster axes are unoriented: y_T along s or -s,
    whichever the arm reaches with the smaller misalignment; z_T from the boom's line to the
    cluster, or turned about s by APPROACH_SWINGS_DEG when that line is inadmissible. Given a
    `clearance` (the collision-aware planner), every swing the arm reaches admissibly is a
    candidate, solved both in task mode and in pose mode (the turn asked for exactly, with the
    wrist's whole range: task mode's straight-insertion term pulls every turn back towards the
    boom's line, to within a few degrees of it), and the one whose insertion sweeps the least
    of the canopy map wins. Approaches in `exclude` ((swing in deg, sign, IK mode) of
    GraspPlan.approach: one already tried and blocked) are not candidates.

    The position must be met within eps_p; the orientation is judged by admissibility rather
    than by IK's eps_R. The straight-insertion term pulls z_T towards the boom, so the reached
    approach often differs from the ideal by more than 10 deg in gamma alone, which SPEC 5.2
    tolerates by the cluster's size (L sin(gamma) + W <= c)."""
    g = robot.model.gripper
    eps_p = robot.model.ik.position_m
    # Approach along the boom's line to the cluster, so that SPEC 2.1's straight-insertion
    # term agrees with the orientation asked for and the solver need not trade beta for it.
    pivot = robot.frames(np.clip(np.zeros(6), *robot.limits))[2][:3, 3]
    modes = ("task", "pose") if clearance is not None else ("task",)
    best, good = None, []
    for swing_deg in APPROACH_SWINGS_DEG:
        for sign in (1.0, -1.0):
            T = grasp_target(sign * np.asarray(s, float), centroid, pivot, np.radians(swing_deg))
            q0 = q_from
            for mode in modes:
                harvest = robot.ik(T, q0=q0, mode=mode)
                q0 = harvest.q  # pose mode starts from the task solution, next to it
                if (swing_deg, sign, mode) in exclude:
                    continue
                R_reached = robot.fk(harvest.q)[:3, :3]
                beta, gamma = misalignment(s, R_reached)
                adm = admissible(length_m, width_m, beta, gamma, g.opening_m, g.band_contact_length_m)
                reached = harvest.position_error_m <= eps_p
                key = (reached, adm.ok, -beta - gamma)
                if best is None or key > best[0]:
                    best = (key, T, harvest, adm, (swing_deg, sign, mode))
                if reached and adm.ok:
                    good.append((key, T, harvest, adm, (swing_deg, sign, mode)))
        if good and clearance is None:
            break
    if clearance is not None and good:
        # the least swept canopy, where it sweeps clearly less than the first tried (the
        # smallest swing): a voxel or two is the map's noise, not an obstacle
        costs = [clearance.cost(np.array(c[2].q)) for c in good]
        k = int(np.argmin(costs))
        best = good[k if costs[k] <= costs[0] - MIN_CLEARANCE_GAIN else 0]
    if best is None:
        return GraspPlan(False, ("no approach left untried",), None, None, np.eye(4), None)
    (reached, _, _), T, harvest, adm, taken = best
    if not reached:
        return GraspPlan(
            False, (f"harvest pose out of reach ({harvest.position_error_m * 1000:.0f} mm off)",), None, None, T, adm
        )
    if not adm.ok:
        return GraspPlan(False, adm.reasons, None, None, T, adm)
    # The approach pose keeps the harvest orientation: back along the z_T actually reached.
    T_approach = robot.fk(harvest.q)
    T_approach[:3, 3] -= standoff_m * T_approach[:3, 2]
    approach = robot.ik(T_approach, q0=harvest.q, mode=taken[2])
    if approach.position_error_m > eps_p:
        return GraspPlan(
            False, (f"approach pose out of reach ({approach.position_error_m * 1000:.0f} mm off)",), None, None, T, adm
        )
    return GraspPlan(True, (), np.array(harvest.q), np.array(approach.q), T, adm, taken)


HANGING = np.array([0.0, 0.0, -1.0])  # a cluster's axis hanging straight down (base frame, z up)


def plan_grasp_or_hanging(
    robot,
    centroid,
    s,
    length_m: float,
    width_m: float,
    q_from: np.ndarray,
    standoff_m: float,
    clearance: SweptClearance | None = None,
    exclude: frozenset = frozenset(),
) -> tuple[GraspPlan, str | None]:
    """plan_grasp for the estimated axis; where SPEC 5.2 refuses that axis (but the pose is
    reachable), for the cluster hanging straight down instead, with the refusal returned.
    One look's axis is least sure where it lies far from hanging, and clusters hang within
    some 25 deg of straight down (tifton's tilt 25 +/- 15 deg), which the gripper's opening
    tolerates (L sin(beta) + W <= g): a wrong guess costs a failed grip, a skip the cluster."""
    plan = plan_grasp(robot, centroid, s, length_m, width_m, q_from, standoff_m, clearance, exclude)
    if not plan.axis_refused:
        return plan, None
    hanging = plan_grasp(robot, centroid, HANGING, length_m, width_m, q_from, standoff_m, clearance, exclude)
    return (hanging, plan.reasons[0]) if hanging.ok else (plan, None)


def recentring_shift(contact, finger_position_m, opening_m: float, width_m: float) -> float | None:
    """The TCP shift along x_T that centres a cluster of width `width_m` that only one finger
    found.

    When one finger meets the cluster and the other closes all the way to the middle without
    it, the whole cluster was on the first finger's side: its centre at least half its width
    from the middle (the first finger's push only moved it towards the other), and, if it did
    not give way, at least half the span left between the middle and that finger's band.
    The larger bound is the shift towards that finger. None when both or neither finger made
    contact."""
    contact = np.asarray(contact, bool)
    if contact.sum() != 1:
        return None
    i = int(np.argmax(contact))
    span = opening_m / 2 - float(np.asarray(finger_position_m, float)[i])
    return FINGER_SIDES_X[i] * max(width_m, span) / 2
