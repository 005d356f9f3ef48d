"""What the arm's contacts with the bush do, read after every physics step: the arm's contact
stretches, collision events among them, and the berries they shed (sim/canopy_physics.py
gives the mechanics).

A contact stretch is a run of steps in which the arm (the gripper and the cameras included)
touches anything, with gaps shorter than QUIET_S; its force is the sum of its contacts'
forces, and the stretch is a collision event when that peaks above the site's
`arm_contact_threshold_n`. A berry whose summed contact force from the arm exceeds its
detachment force is shed: it no longer collides, and the world takes it out of view."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

STRUCK = ("ground", "cane", "cluster")  # what the other side of an arm contact is, by class
QUIET_S = 0.1


@dataclass(frozen=True)
class ArmContact:
    t_start: float
    t_end: float
    peak_n: float
    struck: str  # the class (STRUCK) of the contact that carried the most force at the peak


@dataclass
class CanopyLog:
    """Everything the arm met, for scoring: the world records, listeners read."""

    threshold_n: float
    stretches: list[ArmContact] = field(default_factory=list)
    shed: dict[int, float] = field(default_factory=dict)  # berry id -> when it was knocked off
    touching: ArmContact | None = None  # the stretch under way, up to the last step

    def record(self, t: float, total: float, struck: str) -> None:
        """One step's force on the arm (0: no contact). A stretch ends once the arm has been
        free for QUIET_S: a capsule sliding along a cane chatters in and out of contact."""
        c = self.touching
        if total > 0:
            if c is None:
                self.touching = ArmContact(t, t, total, struck)
            else:
                peak = total > c.peak_n
                self.touching = ArmContact(c.t_start, t, total if peak else c.peak_n, struck if peak else c.struck)
        elif c is not None and t - c.t_end >= QUIET_S:
            self.stretches.append(c)
            self.touching = None

    def since(self, t: float) -> list[ArmContact]:
        """The stretches that began after t, the one under way included."""
        now = [self.touching] if self.touching is not None else []
        return [c for c in self.stretches + now if c.t_start > t]

    def events(self, stretches: list[ArmContact]) -> list[ArmContact]:
        return [c for c in stretches if c.peak_n > self.threshold_n]


class CanopyContacts:
    """The arm's contact forces against the bush, step by step."""

    def __init__(self, model: mujoco.MjModel, arm_root: str, berry_geoms: np.ndarray, detach_n, threshold_n: float):
        # the arm is the tree of bodies under its root body (the world's child it hangs from)
        self.arm_geom = model.body_rootid[model.geom_bodyid] == model.body(arm_root).id
        # the world's own geoms are the ground, but for the canes' stumps; every other body is a cane's
        # segment or a cluster (whose berries are marked below)
        world = model.geom_bodyid == 0
        stump = np.array([model.geom(g).name.startswith("cane") for g in range(model.ngeom)], bool)
        self.kind = np.where(world & ~stump, STRUCK.index("ground"), STRUCK.index("cane"))
        self.berry_of_geom = np.full(model.ngeom, -1, int)
        self.berry_of_geom[berry_geoms] = np.arange(len(berry_geoms))
        self.kind[berry_geoms] = STRUCK.index("cluster")
        self.detach_n = np.asarray(detach_n, float)
        self.log = CanopyLog(threshold_n)
        self._f = np.zeros(6)

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> list[int]:
        """Read this step's contacts; the indices (into the world's berries) of berries shed."""
        total, strongest, struck = 0.0, 0.0, 0
        pull: dict[int, np.ndarray] = {}
        con = data.contact
        g1, g2 = con.geom1[: data.ncon], con.geom2[: data.ncon]
        for i in np.flatnonzero(self.arm_geom[g1] != self.arm_geom[g2]):
            other = g2[i] if self.arm_geom[g1[i]] else g1[i]
            mujoco.mj_contactForce(model, data, int(i), self._f)
            force = float(np.linalg.norm(self._f[:3]))
            total += force
            if force > strongest:
                strongest, struck = force, int(self.kind[other])
            k = self.berry_of_geom[other]
            if k >= 0:  # the force on the berry, in the world frame
                f_world = con.frame[i].reshape(3, 3).T @ self._f[:3]
                pull[k] = pull.get(k, 0.0) + f_world
        self.log.record(float(data.time), total, STRUCK[struck])
        shed = [k for k, f in pull.items() if np.linalg.norm(f) > self.detach_n[k]]
        for k in shed:
            self.log.shed[k] = float(data.time)
        return shed

    def quiet(self, t: float) -> None:
        """No contact at all this step (the world skips reading an empty contact list)."""
        if self.log.touching is not None:
            self.log.record(t, 0.0, STRUCK[0])
