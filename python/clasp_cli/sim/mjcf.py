"""MJCF of the arm (from the robot file) and of a whole scene (arm, field, cameras, light).

The arm follows the robot file's DH rows exactly as the URDF export does: joint i moves
about (or along) z of the frame it starts in, and the fixed part of row i places the body of
joint i+1. MuJoCo's camera looks along its -z with y up; the site gives OpenCV optical frames
(z forward, y down), hence the flip diag(1, -1, -1) below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable
from xml.etree import ElementTree as ET

import numpy as np

from ..devices.camera_model import CameraModel
from ..robot.model import FINGER_SIDES_X, FINGER_THICKNESS_M, PALM_GAP_M, PALM_HALF_THICKNESS_M, RobotModel
from ..robot.urdf import row_fixed_transform
from ..site import Site
from .canopy_physics import (
    BERRY_MASS_KG,
    CLUSTER_SWAY_DAMPING,
    cane_joint_stiffness,
    chain_inertias,
    cluster_sway_stiffness,
    joint_damping,
    stabilising_armature,
)
from .field import LEAF_THICKNESS_M, Field, frame_with_axis

CV_TO_MJ = np.diag([1.0, -1.0, -1.0])
LINK_MASS_KG = (6.0, 3.5, 2.0, 0.45, 0.35, 0.9)  # plausible masses, joint order
ARM_RADIUS_M = (0.06, 0.045, 0.03, 0.025, 0.022, 0.02)
# Collision classes: the arm touches the bush and the ground, never itself; the bush never
# touches itself; leaves only occlude.
ARM_COLLISION = {"contype": "1", "conaffinity": "0"}
BUSH_COLLISION = {"contype": "0", "conaffinity": "1"}
NO_COLLISION = {"contype": "0", "conaffinity": "0"}
TIMESTEP_S = 0.002
CLIP_EXTENT_M = 4.0  # the scene's stated extent: the cameras' clip planes at 0.01 and 50 times it

MATURE_RGBA = np.array([0.20, 0.24, 0.42, 1.0])  # blue with bloom
IMMATURE_RGBA = np.array([0.47, 0.66, 0.30, 1.0])  # green
SEMI_RGBA = np.array([0.62, 0.30, 0.42, 1.0])  # reddish purple
LEAF_RGB = np.array([0.2, 0.42, 0.14])
# Each leaf's shade scales LEAF_RGB, drawn from this range; leaves are drawn in one mesh per
# bin of it (each bin's centre: within 1.1% of the leaf's own shade, 1.2 grey levels).
LEAF_SHADES = np.linspace(0.8, 1.15, 17)
LEAF_SIDES = 10
LEAF_ELLIPSOID_SIDES = 16  # the scene's numslices, with which leaves were drawn as ellipsoids


def fmt(v) -> str:
    return " ".join(f"{x:.6g}" for x in np.ravel(v))


def exact(v) -> str:
    """Every digit (the shortest text that reads back as the same double): a joint limit
    rounded to six digits would move the azimuth's 65 deg by 0.00023 deg."""
    return " ".join(repr(float(x)) for x in np.ravel(v))


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Rotation matrix to MuJoCo's (w, x, y, z) quaternion."""
    m = R
    t = np.trace(m)
    if t > 0:
        s = 2 * math.sqrt(t + 1)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * math.sqrt(1 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (m[k, j] - m[j, k]) / s
        q[i + 1] = 0.25 * s
        q[j + 1] = (m[j, i] + m[i, j]) / s
        q[k + 1] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def camera_element(parent: ET.Element, name: str, T_parent_cam_cv: np.ndarray, cam: CameraModel) -> None:
    ET.SubElement(
        parent,
        "camera",
        name=name,
        pos=fmt(T_parent_cam_cv[:3, 3]),
        quat=fmt(quat_wxyz(T_parent_cam_cv[:3, :3] @ CV_TO_MJ)),
        fovy=f"{cam.vertical_fov_deg:.6g}",
    )


# The fingers' travel reaches a little behind "open" (0): open is where the servo holds the
# finger, not an end stop that would carry its weight for it (and hide that from its current).
FINGER_OPEN_SLACK_M = 0.003
FINGER_MASS_KG = 0.12  # a finger with its band and the band's XC330


def gripper_bodies(tool: ET.Element, robot: RobotModel, finger_gravcomp: bool = True) -> None:
    g = robot.gripper
    half_open, c, h = g.opening_m / 2, g.band_contact_length_m, g.finger_height_m
    ET.SubElement(
        tool,
        "geom",
        name="palm",
        type="box",
        pos=fmt([0, 0, -h / 2 - PALM_GAP_M - PALM_HALF_THICKNESS_M]),
        size=fmt([half_open + FINGER_THICKNESS_M, c / 2, PALM_HALF_THICKNESS_M]),
        rgba="0.2 0.2 0.22 1",
        mass="0.3",
        **ARM_COLLISION,
    )
    # The fingers close along x_T. Their four-bar linkages move the band surfaces on a nearly
    # straight path over this stroke, modelled as slides; the band surfaces face each other.
    for side, sign in zip(("left", "right"), FINGER_SIDES_X):
        finger = ET.SubElement(
            tool,
            "body",
            name=f"finger_{side}",
            pos=fmt([sign * half_open, 0, 0]),
            gravcomp="1" if finger_gravcomp else "0",
        )
        ET.SubElement(
            finger,
            "joint",
            name=f"finger_{side}",
            type="slide",
            axis=fmt([-sign, 0, 0]),
            range=fmt([-FINGER_OPEN_SLACK_M, g.finger_stroke_m]),
            damping="2",
            armature="0.01",
        )
        ET.SubElement(
            finger,
            "geom",
            name=f"band_{side}",
            type="box",
            pos=fmt([sign * FINGER_THICKNESS_M / 2, 0, 0]),
            size=fmt([FINGER_THICKNESS_M / 2, c / 2, h / 2]),
            rgba="0.15 0.15 0.15 1",
            mass=f"{FINGER_MASS_KG}",
            friction="1.2 0.02 0.001",
            **ARM_COLLISION,
        )
    # The catch net beyond the band end (-y_T), open towards the bands.
    ET.SubElement(
        tool,
        "geom",
        name="net",
        type="box",
        pos=fmt([0, -(c / 2 + 0.045), -0.01]),
        size=fmt([half_open, 0.04, 0.03]),
        rgba="0.9 0.9 0.9 0.35",
        mass="0.05",
        **NO_COLLISION,
    )


def arm_bodies(parent: ET.Element, robot: RobotModel, eye_in_hand: tuple[np.ndarray, CameraModel] | None) -> None:
    """The arm's body tree under `parent`, with the gripper and, when given, the eye-in-hand camera."""
    body, origin = parent, np.eye(4)
    for i, j in enumerate(robot.joints):
        # gravcomp: the servos and the self-locking worm hold their position against gravity
        body = ET.SubElement(
            body,
            "body",
            name=f"{j.name}_link",
            pos=fmt(origin[:3, 3]),
            quat=fmt(quat_wxyz(origin[:3, :3])),
            gravcomp="1",
        )
        jtype = "hinge" if j.type == "revolute" else "slide"
        ET.SubElement(
            body,
            "joint",
            name=j.name,
            type=jtype,
            axis=fmt([0, 0, j.sign]),
            range=exact([j.lower, j.upper]),
            damping="5" if i < 2 else "1",
            armature="0.05",
        )
        nxt = row_fixed_transform(j)
        r = ARM_RADIUS_M[i]
        end = nxt[:3, 3]
        if i == len(robot.joints) - 1:
            # the last link reaches the palm's back, not the TCP between the fingers: the
            # jaws are open space, where the cluster goes
            end = end - nxt[:3, 2] * (robot.gripper.palm_back_m + r)
        if j.type == "prismatic":  # the sliding beam, out to the next joint
            ET.SubElement(
                body,
                "geom",
                name=f"{j.name}_beam",
                type="capsule",
                fromto=fmt([0, 0, 0.25, *end]),
                size=f"{r}",
                rgba="0.75 0.75 0.78 1",
                mass=f"{LINK_MASS_KG[i]}",
                **ARM_COLLISION,
            )
        elif np.linalg.norm(nxt[:3, 3]) > 1e-6:
            ET.SubElement(
                body,
                "geom",
                name=f"{j.name}_geom",
                type="capsule",
                fromto=fmt([0, 0, 0, *end]),
                size=f"{r}",
                rgba="0.55 0.57 0.6 1",
                mass=f"{LINK_MASS_KG[i]}",
                **ARM_COLLISION,
            )
        else:
            ET.SubElement(
                body,
                "geom",
                name=f"{j.name}_geom",
                type="sphere",
                size=f"{r}",
                rgba="0.55 0.57 0.6 1",
                mass=f"{LINK_MASS_KG[i]}",
                **ARM_COLLISION,
            )
        origin = nxt
    tool = ET.SubElement(
        body, "body", name="tool", pos=fmt(origin[:3, 3]), quat=fmt(quat_wxyz(origin[:3, :3])), gravcomp="1"
    )
    ET.SubElement(tool, "site", name="tcp", size="0.004", rgba="1 0 0 1")
    gripper_bodies(tool, robot)
    if eye_in_hand:
        T_tool_cam, model = eye_in_hand
        camera_element(tool, "eye_in_hand", T_tool_cam, model)


# A stepper's rotor reaches its pull-out torque one full step (1.8 deg) behind where its
# driver has put the field; through the arm's ~40:1 gearboxes (47:1 and 40:1) that is about
# 0.8 mrad at the joint. A stepper joint is that stiff up to its stall torque (the robot
# file's), and slips beyond it: a cane leaning on the boom with 30 N moves it a fraction of a
# millimetre, where a servo of the Dynamixels' 2500 N m/rad gave way 10-20 mm at the TCP (on dev
# seed 208: 23 N m on the elevation held it 9 mrad short). Approximation: past its stall the
# elevation is back-driven here like the belt-driven azimuth, where its self-locking worm holds.
STEPPER_STALL_ANGLE_RAD = math.radians(1.8) / 40


def actuators(root: ET.Element, robot: RobotModel) -> None:
    """Position servos on every joint: the profile follower in world.py feeds their setpoints
    (steppers: the firmware's trapezoid; Dynamixels: their profile), stiff enough to track it;
    a stepper's as stiff as its rotor holds (STEPPER_STALL_ANGLE_RAD). Every one gives no more
    than its stall torque (the robot file's): past it, what the arm meets drives it back."""
    act = ET.SubElement(root, "actuator")
    for j, a in zip(robot.joints, robot.actuators):
        if a.kind == "stepper":
            kp = a.stall_effort / STEPPER_STALL_ANGLE_RAD
        else:
            kp = 4000 if j.type == "prismatic" else 2500
        ET.SubElement(
            act,
            "position",
            name=j.name,
            joint=j.name,
            kp=f"{kp:g}",
            kv=f"{kp / 25:g}",
            ctrlrange=exact([j.lower, j.upper]),
            forcelimited="true",
            forcerange=exact([-a.stall_effort, a.stall_effort]),
        )
    for side in ("left", "right"):
        ET.SubElement(
            act,
            "position",
            name=f"finger_{side}",
            joint=f"finger_{side}",
            kp="300",
            kv="6",
            ctrlrange=fmt([0, robot.gripper.finger_stroke_m]),
        )


def _root(name: str) -> ET.Element:
    root = ET.Element("mujoco", model=name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    option = ET.SubElement(root, "option", timestep=f"{TIMESTEP_S:g}", integrator="implicitfast")
    # MuJoCo's sleeping islands: a cane or cluster at rest costs its dynamics nothing until
    # the arm touches it (a stop's bush is ~130 degrees of freedom to the arm's 8)
    ET.SubElement(option, "flag", sleep="enable")
    return root


def robot_mjcf(robot: RobotModel) -> str:
    """The arm alone (with gripper), on a floor: for `clasp robot mjcf` and other simulators."""
    root = _root(robot.name)
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0 0 3", dir="0 0 -1", directional="true")
    ET.SubElement(world, "geom", name="floor", type="plane", size="3 3 0.1", rgba="0.5 0.5 0.5 1", **BUSH_COLLISION)
    arm_bodies(world, robot, None)
    actuators(root, robot)
    return _text(root)


def sun(site: Site, hour: float) -> tuple[np.ndarray, float]:
    """Direction the sunlight travels and its relative strength, from the hour: low in the east
    in the morning, high at solar noon, low in the west in the evening; weaker when low. The
    row runs along y with the robot facing +x, taken as facing west."""
    span = max(1e-6, (site.light.hours[1] - site.light.hours[0]) / 2 + 1.0)
    phase = (hour - site.light.solar_noon) / span  # -1 morning .. +1 evening
    elevation = site.light.max_sun_elevation_rad * max(0.15, 1 - phase**2)
    azimuth = math.pi / 2 * phase  # from behind the row (+x) towards the sides
    to_sun = np.array(
        [math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation)]
    )
    return -to_sun, 0.35 + 0.65 * math.sin(elevation)


@dataclass(frozen=True)
class SceneMJCF:
    """One stop's scene as two MJCF models. `robot` is what MuJoCo steps: the arm with its
    gripper and cameras, the ground, the platform, the light, any extras (a calibration
    board), the leaves, merged into a mesh per shade (a mesh must be drawn from the model
    whose render context holds it; 17 geoms cost a step nothing), and the canes and clusters
    on their spring joints, hidden, in contact with the arm (canopy_bodies). `canopy` is the
    bush as it is drawn: the same canes and clusters with the same joints, and the twigs,
    touching nothing; it takes the stepped copy's joint positions before a frame
    (SimWorld.pose_canopy) and is drawn into it (sim/render.py), culled to what the camera
    sees (with the leaves as ~7000 ellipsoids in the stepped model, 51 of the 59 us a step
    took went to recomputing their poses)."""

    robot: str
    robot_assets: dict[str, bytes]  # the leaves' meshes (.msh) by file name
    canopy: str


def scene_mjcf(
    robot: RobotModel,
    site: Site,
    f: Field,
    global_cam: CameraModel,
    eye_cam: CameraModel,
    extras: Callable[[ET.Element], None] | None = None,
) -> SceneMJCF:
    """The scene of one stop; `extras` adds to the robot's model (a calibration board) before
    it is written."""
    root = _root(f"{site.name}-stop{f.stop}")
    # MuJoCo scales the clip planes by the model's extent: stated, so that the planes (4 cm to
    # 200 m) do not depend on what the robot's model happens to span without the canopy.
    ET.SubElement(root, "statistic", extent=f"{CLIP_EXTENT_M:g}", center="0 0 0")
    width = max(global_cam.intrinsics.width, eye_cam.intrinsics.width)
    height = max(global_cam.intrinsics.height, eye_cam.intrinsics.height)
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth=str(width), offheight=str(height))
    # Spheres, capsules and ellipsoids (every berry and leaf) drawn with 16 x 10 facets instead
    # of MuJoCo's 28 x 16: the bush is ~7000 of them, and Mesa draws them on the CPU. A lit global
    # frame 1.04 -> 0.52 s; 5% of its pixels change, by 0.9 grey levels on average (silhouettes).
    ET.SubElement(visual, "quality", shadowsize="0", numslices="16", numstacks="10")
    ET.SubElement(visual, "headlight", ambient="0.35 0.35 0.35", diffuse="0.25 0.25 0.25", specular="0 0 0")
    ET.SubElement(visual, "map", znear="0.01", zfar="50")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset,
        "texture",
        name="sky",
        type="skybox",
        builtin="gradient",
        rgb1="0.55 0.7 0.92",
        rgb2="0.92 0.94 0.98",
        width="256",
        height="256",
    )
    ET.SubElement(
        asset,
        "texture",
        name="soil",
        type="2d",
        builtin="checker",
        rgb1="0.42 0.34 0.24",
        rgb2="0.36 0.4 0.22",
        width="256",
        height="256",
    )
    ET.SubElement(asset, "material", name="soil", texture="soil", texrepeat="40 40")
    world = ET.SubElement(root, "worldbody")
    direction, strength = sun(site, f.hour)
    ET.SubElement(
        world,
        "light",
        name="sun",
        directional="true",
        castshadow="false",
        pos="0 0 5",
        dir=fmt(direction),
        diffuse=fmt(strength * np.array([0.8, 0.77, 0.7])),
        specular="0.1 0.1 0.1",
    )
    ET.SubElement(
        world,
        "geom",
        name="ground",
        type="plane",
        pos=fmt([0, 0, f.ground_z_m]),
        size="15 15 0.1",
        material="soil",
        **BUSH_COLLISION,
    )
    ET.SubElement(
        world,
        "geom",
        name="platform",
        type="box",
        pos=fmt([-0.2, 0, -site.platform_height_m / 2]),
        size=fmt([0.45, 0.35, site.platform_height_m / 2]),
        rgba="0.15 0.15 0.15 1",
        **NO_COLLISION,
    )  # the arm's base stands on it
    camera_element(world, "global", site.global_camera.T, global_cam)
    arm_bodies(world, robot, (site.eye_in_hand_camera.T, eye_cam))
    canopy_bodies(world, site, f)
    meshes = leaf_geoms(asset, world, f)
    if extras is not None:
        extras(root)
    actuators(root, robot)
    return SceneMJCF(_text(root), meshes, canopy_mjcf(site, f))


def canopy_mjcf(site: Site, f: Field) -> str:
    """The canes, twigs and berries of one stop as they are drawn: the bodies and joints of
    canopy_bodies, none of whose geoms collides."""
    root = ET.Element("mujoco", model=f"{site.name}-stop{f.stop}-canopy")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    world = ET.SubElement(root, "worldbody")
    rng = np.random.default_rng([f.seed, f.stop, 7])
    rgba = {}
    for b in f.berries:
        base = MATURE_RGBA if b.mature else (SEMI_RGBA if b.semi_mature else IMMATURE_RGBA)
        rgba[b.id] = np.clip(base + np.r_[rng.normal(0, 0.03, 3), 0], 0, 1)
    for k, c in enumerate(f.twigs):  # the twigs the clusters hang from: they hide, they do not block
        ET.SubElement(
            world,
            "geom",
            name=f"twig{k}",
            type="capsule",
            fromto=fmt([*c.p0, *c.p1]),
            size=f"{c.radius_m:.5g}",
            rgba="0.42 0.36 0.2 1",
            **NO_COLLISION,
        )
    canopy_bodies(world, site, f, berry_rgba=rgba)
    return _text(root)


CANE_RGBA = "0.36 0.27 0.18 1"
PHYSICAL_GROUP = "3"  # the stepped copy of the bush: MuJoCo's default options draw groups 0-2 only


def canopy_bodies(world: ET.Element, site: Site, f: Field, berry_rgba: dict | None = None) -> None:
    """The stop's canes and clusters as bodies on spring joints (sim/canopy_physics.py). With
    `berry_rgba` they are drawn and touch nothing (canopy_mjcf); without, they are the copy
    the robot's model steps: hidden, in contact with the arm and the gripper. Both copies have
    the same joints in the same order, so the drawn one takes the stepped one's positions."""
    mech = site.canopy.mechanics
    drawn = berry_rgba is not None
    look = NO_COLLISION if drawn else {**BUSH_COLLISION, "group": PHYSICAL_GROUP}
    for k, cane in enumerate(f.canes):
        cane_chain(world, f"cane{k}", cane, mech, {**look, "rgba": CANE_RGBA} if drawn else look)
    for c in f.clusters:
        arm = float(np.linalg.norm(c.centroid - c.top))
        stiffness = cluster_sway_stiffness(arm)
        inertia = BERRY_MASS_KG * len(c.berries) * arm**2
        body = ET.SubElement(world, "body", name=f"cluster{c.id}", pos=fmt(c.top), gravcomp="1")
        ET.SubElement(
            body,
            "joint",
            name=f"cluster{c.id}",
            type="ball",
            stiffness=f"{stiffness:.6g}",
            damping=f"{joint_damping(stiffness, max(inertia, 1e-9), CLUSTER_SWAY_DAMPING):.6g}",
        )
        for i in c.berries:
            b = f.berries[i]
            ET.SubElement(
                body,
                "geom",
                name=f"berry{b.id}",
                type="sphere",
                pos=fmt(b.p - c.top),
                size=f"{b.diameter_m / 2:.5g}",
                mass=f"{BERRY_MASS_KG}",
                **({**look, "rgba": fmt(berry_rgba[b.id])} if drawn else look),
            )


def cane_chain(world: ET.Element, name: str, cane, mech, look: dict) -> None:
    """A cane from its crown up: the stump, then `cane_segments` capsules, each on two hinges
    across the cane at the middle of the segment it stands for (sim/canopy_physics.py)."""
    length = float(np.linalg.norm(cane.p1 - cane.p0))
    up = (cane.p1 - cane.p0) / length
    n = mech.cane_segments
    seg = length / n
    frame = np.column_stack([frame_with_axis(up), up])
    stiffness = cane_joint_stiffness(mech.cane_modulus_pa, cane.radius_m, seg)
    inertias = chain_inertias(cane.radius_m, length, n, mech.wood_density_kg_m3)
    size, density = f"{cane.radius_m:.5g}", f"{mech.wood_density_kg_m3:g}"
    ET.SubElement(
        world,
        "geom",
        name=f"{name}_stump",
        type="capsule",
        fromto=fmt([*cane.p0, *(cane.p0 + up * seg / 2)]),
        size=size,
        **look,
    )
    parent, pos, quat = world, cane.p0 + up * seg / 2, quat_wxyz(frame)
    for i in range(n):
        body = ET.SubElement(parent, "body", name=f"{name}_{i}", pos=fmt(pos), gravcomp="1")
        if quat is not None:
            body.set("quat", fmt(quat))
        armature = stabilising_armature(stiffness, inertias[i], TIMESTEP_S)
        damping = joint_damping(stiffness, inertias[i] + armature, mech.damping_ratio)
        for axis, label in (("1 0 0", "x"), ("0 1 0", "y")):
            ET.SubElement(
                body,
                "joint",
                name=f"{name}_{i}{label}",
                type="hinge",
                axis=axis,
                stiffness=f"{stiffness:.6g}",
                damping=f"{damping:.6g}",
                armature=f"{armature:.6g}",
            )
        top = seg if i < n - 1 else seg / 2
        ET.SubElement(
            body,
            "geom",
            name=f"{name}_{i}",
            type="capsule",
            fromto=fmt([0, 0, 0, 0, 0, top]),
            size=size,
            density=density,
            **look,
        )
        parent, pos, quat = body, np.array([0.0, 0.0, top]), None


def leaf_geoms(asset: ET.Element, world: ET.Element, f: Field) -> dict[str, bytes]:
    """The stop's leaves as a mesh geom per shade (LEAF_SHADES), and the meshes by file name."""
    rng = np.random.default_rng([f.seed, f.stop, 8])
    shades = rng.uniform(LEAF_SHADES[0], LEAF_SHADES[-1], len(f.leaves))
    bins = np.clip(np.searchsorted(LEAF_SHADES, shades) - 1, 0, len(LEAF_SHADES) - 2)
    meshes = {}
    for k in np.unique(bins):
        meshes[f"leaves{k}.msh"] = leaf_mesh([leaf for leaf, b in zip(f.leaves, bins) if b == k])
        ET.SubElement(asset, "mesh", name=f"leaves{k}", file=f"leaves{k}.msh", inertia="shell")
        ET.SubElement(
            world,
            "geom",
            name=f"leaves{k}",
            type="mesh",
            mesh=f"leaves{k}",
            rgba=fmt(np.clip(LEAF_RGB * (LEAF_SHADES[k] + LEAF_SHADES[k + 1]) / 2, 0, 1)) + " 1",
            **NO_COLLISION,
        )
    return meshes


def leaf_mesh(leaves) -> bytes:
    """Leaves as one mesh in MuJoCo's binary .msh format: each a flat polygon of LEAF_SIDES
    sides with the area the leaf had as an ellipsoid, a face towards either side of it, LEAF_THICKNESS_M
    apart, with the leaf's normal (flat shading). 16 triangles a leaf where an ellipsoid took
    320, and one draw call for all of them."""
    k = LEAF_SIDES
    angle = 2 * np.pi * np.arange(k) / k
    # the area the ellipsoids they replace showed face-on: a polygon of `numslices` sides
    # inscribed in the ellipse
    inscribed = LEAF_ELLIPSOID_SIDES * np.sin(2 * np.pi / LEAF_ELLIPSOID_SIDES)
    to_area = np.sqrt(inscribed / (k * np.sin(2 * np.pi / k)))
    p = np.array([leaf.p for leaf in leaves])
    R = np.array([leaf.R for leaf in leaves])  # columns: length, width, normal
    a = np.array([leaf.length_m for leaf in leaves])[:, None] / 2 * to_area * np.cos(angle)
    b = np.array([leaf.width_m for leaf in leaves])[:, None] / 2 * to_area * np.sin(angle)
    rim = p[:, None] + a[..., None] * R[:, None, :, 0] + b[..., None] * R[:, None, :, 1]
    n = np.repeat(R[:, None, :, 2], k, axis=1)
    half = LEAF_THICKNESS_M / 2
    vertices = np.concatenate([rim + half * n, rim - half * n], axis=1).reshape(-1, 3)
    normals = np.concatenate([n, -n], axis=1).reshape(-1, 3)
    fan = np.array([[0, j, j + 1] for j in range(1, k - 1)])
    first = 2 * k * np.arange(len(leaves))[:, None, None]
    # counter-clockwise as seen from the side each face faces
    faces = np.concatenate([first + fan, first + k + fan[:, ::-1]], axis=1).reshape(-1, 3)
    header = np.array([len(vertices), len(normals), 0, len(faces)], np.int32)
    return b"".join(
        x.tobytes() for x in (header, vertices.astype(np.float32), normals.astype(np.float32), faces.astype(np.int32))
    )


def _text(root: ET.Element) -> str:
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"
