"""Gripper physics on a MuJoCo bench: the finger servos, the bands, and berry detachment.

The gripper is the arm's own (mjcf.gripper_bodies), fixed with y_T up and z_T horizontal.
- Finger servo (XC330, current-based position mode): a position actuator whose closing force
  is limited to K_F * (goal current - unloaded current); its present current is the unloaded
  friction current (with noise) + actuator force / K_F, signed (positive closing), so that a
  finger holding its own weight shows it (the gripper is fixed here; gravity turns instead).
- Bands: while rolling, each band drives what it touches along -y_T with the traction
  T = min(mu_eff(d) * N, F_sat(d)), N the contact force pressing on the band's face from
  MuJoCo (along the closing axis: see _contacts), d the
  object's width (a sphere's diameter, a cluster's width). SPEC 6 reports force as the
  equivalent single-side force on one berry: a berry in a band's contact zone resists that
  band's whole traction through its pedicel until it lets go.
- Berries are bodies welded to their cluster, which hangs from its top (where the peduncle
  leaves the twig) on a ball joint with a spring: a finger that meets the cluster first pushes
  it over towards the other, as a hanging cluster gives way in the field, instead of holding it
  where it hung. A berry detaches when its pull exceeds its detachment force (the weld is
  released), then the band carries it off and it drops into the net.

Calibration constants and the figure that fixes each (SPEC 6):
- K_F = 0.1 N/mA and MU_EFF_23 = 0.9: their product is the 0.09 N/mA slope at 23 mm.
- MU_EFF_EXP = 1.37: the slope grows to 0.16 N/mA at 35 mm (ln(0.16/0.09) / ln(35/23)).
- F_SAT_23 = 2.34 N, F_SAT_EXP = 0.66: saturation 2.34 N at 23 mm and 3.09 N at 35 mm.
- TRACTION_CV = 0.03: the band's grip varies from grasp to grasp (1.4-3.7% repeatability).
- UNLOADED_MA = 25, CURRENT_NOISE_MA = 1.5: XC330 friction current at this load and noise.
  The finger servos' present current is signed (see finger_current): with the wrist rolled, a
  finger's weight along x_T (0.12 kg, up to 1.2 N) is in mu_i, not in the grip.
- ROLL_OFF_S = 0.7: under a pull above its detachment force a berry is rolled off its pedicel,
  which twists over several band passes. A band shares its rolling between the berries it
  pulls hard enough, so it frees them in turn, about one per ROLL_OFF_S (each berry needs an
  exponential amount of rolling of this mean, scaled by the band speed) however many it
  touches: throughput follows the cluster's size. The figure that fixes it is the field's
  hand-aligned 32 berries/min (SPEC 7): `clasp gripper selectivity --site tifton --seeds 1:5`
  (71 clusters) harvests 33.0 mature berries per minute of harvest, pooled, at 90.3% mature
  and 3.1% immature detached, under SPEC 5.4's own controller (the site's gripper_controller
  with vision_stall_checks: 0 and hold_at_full_closure: 0; the controller's stall stop ends
  stuck grips sooner, and its hold at full closure harvests small clusters).
- CLUSTER_SWAY_N_PER_M = 50: how hard a cluster resists a sideways push at its centroid. SPEC
  gives no figure; a fruiting twig 2.5 mm thick and 5-10 cm long, as green wood (E about
  2 GPa), bends at 10-90 N/m (3EI/L^3). Attached berries are carried weightless (gravcomp):
  the drawn pose is already the one they hang in.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from xml.etree import ElementTree as ET

import mujoco
import numpy as np

from .. import _bands
from ..robot.model import FINGER_SIDES_X, RobotModel
from .canopy_physics import BERRY_MASS_KG, CLUSTER_SWAY_DAMPING, cluster_sway_stiffness, joint_damping
from .field import Berry, Cluster
from .mjcf import FINGER_MASS_KG, fmt, gripper_bodies, quat_wxyz

K_F_N_PER_A = 100.0  # 0.1 N/mA
MU_EFF_23 = 0.9
MU_EFF_EXP = 1.37
F_SAT_23_N = 2.34
F_SAT_EXP = 0.66
TRACTION_CV = 0.03
UNLOADED_A = 0.025
UNLOADED_SPREAD_A = 0.003  # the two fingers differ
CURRENT_NOISE_A = 0.0015
FT_NOISE_N = 0.005  # Nano17 resolution scale
ROLL_OFF_S = 0.7  # at BAND_SPEED_M_S
BAND_SPEED_M_S = 0.06
# 2 ms, the weld's time constant twice that (MuJoCo's stable least). 4 ms was tried for speed
# (issue 25): the force sweep kept its slopes, saturations and knees to three digits and the
# selectivity survey its 32 berries/min, but on the 100 evaluation sessions (seeds 1000-1099,
# 1000 clusters) "no bilateral contact" fell from 43 to 14 with reach and perception unchanged:
# a field failure mode the coarser step designed away, so the bench stays at 2 ms.
TIMESTEP = 0.002
WELD_SOLREF = f"{2 * TIMESTEP} 1"
# Tool frame in the bench's world: y_T up (the cluster hangs along -y_T), z_T horizontal.
R_WORLD_TOOL = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def mu_eff(d_m: float) -> float:
    return MU_EFF_23 * (d_m / 0.023) ** MU_EFF_EXP


def f_sat(d_m: float) -> float:
    return F_SAT_23_N * (d_m / 0.023) ** F_SAT_EXP


def unloaded_current(rng: np.random.Generator) -> np.ndarray:
    """The two finger servos' friction currents (they differ)."""
    return UNLOADED_A + rng.uniform(-UNLOADED_SPREAD_A, UNLOADED_SPREAD_A, 2)


def holding_current(gravity_tool: np.ndarray) -> np.ndarray:
    """What each open finger servo draws, above its friction current, to hold the finger's
    weight where it is: gravity's part along the finger's closing direction (-FINGER_SIDES_X[i]
    x_T), over the servo's force constant, with the sign that holds it back."""
    along_closing = -np.asarray(FINGER_SIDES_X) * float(np.asarray(gravity_tool, float)[0])
    return -FINGER_MASS_KG * along_closing / K_F_N_PER_A


@dataclass
class BenchBerry:
    berry: Berry
    body: int = -1
    geom: int = -1
    weld: int = -1
    roll_off_s: float = 0.0  # how long it takes to roll this berry off (drawn per berry)


@dataclass(frozen=True)
class GraspContents:
    """What lies between the fingers: berries at tool-frame positions, the tops their clusters
    hang from, and the width that sets the bands' traction (the cluster's)."""

    berries: list[Berry]
    p_tool: np.ndarray  # (N, 3)
    width_m: float
    tops_tool: dict[int, np.ndarray] = field(default_factory=dict)  # cluster id -> its top


def hand_aligned(cluster: Cluster, berries: list[Berry]) -> GraspContents:
    """The cluster centred at the TCP with its axis along -y_T, as a person aligns it."""
    s = cluster.axis
    target = -np.array([0.0, 1.0, 0.0])
    v, c = np.cross(s, target), float(np.dot(s, target))
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    R_align = np.eye(3) + K + K @ K / (1 + c) if c > -0.999 else np.diag([1.0, -1.0, -1.0])
    return GraspContents(
        berries,
        np.array([R_align @ (b.p - cluster.centroid) for b in berries]),
        cluster.width_m,
        {cluster.id: R_align @ (cluster.top - cluster.centroid)},
    )


def in_the_jaws(
    robot: RobotModel, T_base_tool: np.ndarray, berries: list[Berry], clusters: list[Cluster]
) -> GraspContents:
    """The berries of a field whose spheres reach into the gripper's open jaws at this tool
    pose (true positions: the grasp as it really is, errors included)."""
    g = robot.gripper
    R, t = T_base_tool[:3, :3], T_base_tool[:3, 3]
    inside, p_tool = [], []
    for b in berries:
        p = R.T @ (b.p - t)
        r = b.diameter_m / 2
        if (
            abs(p[0]) < g.opening_m / 2
            and abs(p[1]) < g.band_contact_length_m / 2 + r
            and abs(p[2]) < g.finger_height_m / 2 + r
        ):
            # A berry the open band would overlap was pushed inwards by it on the way in: the
            # approach, not a squeeze, put it there.
            half = g.opening_m / 2 - r - 0.0005
            inside.append(b)
            p_tool.append(np.array([np.clip(p[0], -half, half), p[1], p[2]]))
    counts: dict[int, int] = {}
    for b in inside:
        counts[b.cluster] = counts.get(b.cluster, 0) + 1
    width = clusters[max(counts, key=counts.get)].width_m if counts else 0.0
    return GraspContents(
        inside, np.array(p_tool).reshape(-1, 3), width, {k: R.T @ (clusters[k].top - t) for k in counts}
    )


@dataclass
class BenchLog:
    t: list = field(default_factory=list)
    fz: list = field(default_factory=list)


class GripperBench:
    """The gripper fixed in space with a sphere (on the force sensor) or a cluster between the
    fingers. `gravity_tool` rotates gravity instead of the gripper (wrist pitch/roll grid)."""

    def __init__(
        self,
        robot: RobotModel,
        seed: int,
        sphere_d_m: float | None = None,
        grasp: "GraspContents | None" = None,
        gravity_world=(0, 0, -9.81),
        unloaded_a=None,
    ):
        self.robot, self.rng = robot, np.random.default_rng([seed, 0x6B1])
        root = ET.Element("mujoco", model="gripper-bench")
        ET.SubElement(root, "compiler", angle="radian", autolimits="true")
        ET.SubElement(
            root,
            "option",
            timestep=f"{TIMESTEP}",
            gravity=fmt(gravity_world),
            integrator="implicitfast",
            cone="pyramidal",
        )
        world = ET.SubElement(root, "worldbody")
        tool = ET.SubElement(world, "body", name="tool", quat=fmt(quat_wxyz(R_WORLD_TOOL)))
        gripper_bodies(tool, robot, finger_gravcomp=False)
        act = ET.SubElement(root, "actuator")
        stroke = robot.gripper.finger_stroke_m
        for side in ("left", "right"):
            # stiff, as a Dynamixel in current-based position mode: the current limit bounds the force
            ET.SubElement(
                act,
                "position",
                name=f"finger_{side}",
                joint=f"finger_{side}",
                kp="3000",
                kv="30",
                ctrlrange=fmt([0, stroke]),
                forcelimited="true",
                forcerange="-1 1",
            )
        self.width_m = sphere_d_m
        self.berries: list[BenchBerry] = []
        if sphere_d_m is not None:
            ET.SubElement(
                world,
                "geom",
                name="sphere",
                type="sphere",
                size=f"{sphere_d_m / 2}",
                rgba="0.8 0.8 0.8 1",
                contype="1",
                conaffinity="1",
                friction="1 0.01 0.001",
            )
        if grasp is not None:
            self._add_berries(root, world, grasp)
        self.model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.act = np.array([m.actuator(f"finger_{s}").id for s in ("left", "right")])
        self.qadr = np.array([m.jnt_qposadr[m.joint(f"finger_{s}").id] for s in ("left", "right")])
        self.band_geom = np.array([m.geom(f"band_{s}").id for s in ("left", "right")])
        self.sphere_geom = m.geom("sphere").id if sphere_d_m is not None else -1
        for bb in self.berries:
            bb.body, bb.geom, bb.weld = (
                m.body(f"b{bb.berry.id}").id,
                m.geom(f"b{bb.berry.id}").id,
                m.equality(f"w{bb.berry.id}").id,
            )
            bb.roll_off_s = float(self.rng.exponential(ROLL_OFF_S))
        self.mu_true = unloaded_current(self.rng) if unloaded_a is None else np.asarray(unloaded_a, float)
        self.grip = 1.0 + self.rng.normal(0, TRACTION_CV)  # this grasp's band traction
        self.goal_current = self.mu_true.copy()
        self.bands_on = False
        self.band_speed = BAND_SPEED_M_S
        self.fz_log = BenchLog()
        mujoco.mj_forward(self.model, self.data)
        width = self.width_m or 0.0
        self.bands = _bands.Bands(
            self.model,
            self.data,
            band_geom=self.band_geom,
            sphere_geom=self.sphere_geom,
            geom=[bb.geom for bb in self.berries],
            body=[bb.body for bb in self.berries],
            weld=[bb.weld for bb in self.berries],
            detach_force_n=[bb.berry.detach_force_n for bb in self.berries],
            roll_off_s=[bb.roll_off_s for bb in self.berries],
            closing_axis=R_WORLD_TOOL[:, 0],
            down_band=R_WORLD_TOOL @ np.array([0.0, -1.0, 0.0]),
            mu=mu_eff(width) * self.grip,
            saturation_n=f_sat(width),
        )

    def _add_berries(self, root, world, grasp: "GraspContents") -> None:
        """Each berry a body on a free joint at its tool-frame position, welded to its cluster's
        body, which swings about the cluster's top (see CLUSTER_SWAY_N_PER_M)."""
        eq = ET.SubElement(root, "equality")
        self.width_m = grasp.width_m
        for cid, top in grasp.tops_tool.items():
            mine = np.array([p for b, p in zip(grasp.berries, grasp.p_tool) if b.cluster == cid]).reshape(-1, 3)
            arm = float(np.linalg.norm(mine.mean(axis=0) - top)) if len(mine) else 0.0
            stiffness = cluster_sway_stiffness(arm)
            inertia = BERRY_MASS_KG * len(mine) * arm**2
            damping = joint_damping(stiffness, inertia, CLUSTER_SWAY_DAMPING)
            body = ET.SubElement(world, "body", name=f"c{cid}", pos=fmt(R_WORLD_TOOL @ top), gravcomp="1")
            ET.SubElement(body, "joint", type="ball", stiffness=f"{stiffness:.6g}", damping=f"{damping:.6g}")
            # the berries' inertia about the top, on the body itself: through the soft welds
            # alone, the spring would swing a near-massless body unstably fast
            ET.SubElement(
                body,
                "inertial",
                pos="0 0 0",
                mass=f"{BERRY_MASS_KG * max(len(mine), 1)}",
                diaginertia=fmt([max(inertia, 1e-8)] * 3),
            )
        for b, p_tool in zip(grasp.berries, grasp.p_tool):
            body = ET.SubElement(world, "body", name=f"b{b.id}", pos=fmt(R_WORLD_TOOL @ p_tool), gravcomp="1")
            ET.SubElement(body, "freejoint")
            ET.SubElement(
                body,
                "geom",
                name=f"b{b.id}",
                type="sphere",
                size=f"{b.diameter_m / 2:.5g}",
                mass=f"{BERRY_MASS_KG}",
                rgba="0.2 0.24 0.42 1" if b.mature else "0.47 0.66 0.3 1",
                contype="1",
                conaffinity="1",
                friction="0.8 0.01 0.001",
            )
            hung = {"body2": f"c{b.cluster}"} if b.cluster in grasp.tops_tool else {}
            ET.SubElement(eq, "weld", name=f"w{b.id}", body1=f"b{b.id}", solref=WELD_SOLREF, **hung)
            self.berries.append(BenchBerry(b))

    # -- the servo and band models -----------------------------------------------------------
    def set_fingers(self, position_m: np.ndarray, goal_current_a: np.ndarray) -> None:
        # The goal current bounds the present current's magnitude, mu + F / K_F (F > 0 closing):
        # the closing force up to K_F (goal - mu), the opening one down to -K_F (goal + mu).
        self.goal_current = np.asarray(goal_current_a, float)
        closing = K_F_N_PER_A * np.clip(self.goal_current - self.mu_true, 0.0, None)
        opening = K_F_N_PER_A * (np.abs(self.goal_current) + self.mu_true)
        self.model.actuator_forcerange[self.act] = np.column_stack([-opening, np.maximum(closing, 1e-4)])
        self.data.ctrl[self.act] = np.clip(position_m, 0.0, self.robot.gripper.finger_stroke_m)

    def set_bands(self, speed_m_s: float) -> None:
        self.band_speed = abs(float(speed_m_s))
        self.bands_on = self.band_speed > 0

    def finger_current(self) -> np.ndarray:
        """Signed, positive closing, as an XC330 reports it: a finger that holds its own weight
        back, or up, draws that current too, so mu_i measured in the grasp pose takes gravity
        in and the setpoints above it are forces on the cluster whichever way the wrist turns."""
        force = self.data.actuator_force[self.act]
        return self.mu_true + force / K_F_N_PER_A + self.rng.normal(0, CURRENT_NOISE_A, 2)

    def finger_position(self) -> np.ndarray:
        return self.data.qpos[self.qadr].copy()

    @property
    def attached(self) -> np.ndarray:
        """Which berries (in self.berries' order) still hang on their pedicels."""
        return self.bands.attached

    def step(self, duration_s: float) -> None:
        """Advance the physics; the bands pull what they touch and berries let go.

        Each 2 ms step runs in clasp_cli._bands (cpp/mujoco/band_traction.cpp), which reads the
        band contacts' normal forces as mj_contactForce does on this pyramidal cone (the sum of a
        contact's pyramid edge forces), keeps the share along the closing axis x_T (a berry
        squeezed against the band box's top, bottom or end face is not pressed into the band),
        pulls each touched berry by the band's traction min(mu_eff(d) grip N, F_sat(d)), rolls
        the ones pulled past their detachment force in turn (ROLL_OFF_S) and carries the loose
        ones towards the net."""
        n = max(1, int(round(duration_s / TIMESTEP)))
        advance = TIMESTEP * self.band_speed / BAND_SPEED_M_S if self.bands_on else 0.0
        t, pull = self.bands.step(n, advance)
        if self.sphere_geom >= 0:
            self.fz_log.t.extend(t.tolist())
            self.fz_log.fz.extend((pull + self.rng.normal(0, FT_NOISE_N, n)).tolist())

    def vision_count(self, miss_rate: float = 0.2) -> int:
        """One frame's count of mature berries left on the cluster, with the detector's misses."""
        return int(
            sum(on and bb.berry.mature and self.rng.random() > miss_rate for bb, on in zip(self.berries, self.attached))
        )

    def detached(self) -> dict:
        """The berries the bands took off, by maturity, and how many of each were held."""
        gone = [bb for bb, on in zip(self.berries, self.attached) if not on]
        mature = sum(bb.berry.mature for bb in gone)
        return {
            "mature_detached": mature,
            "mature_total": sum(bb.berry.mature for bb in self.berries),
            "immature_detached": len(gone) - mature,
            "immature_total": sum(not bb.berry.mature for bb in self.berries),
        }
