"""Simulator benchmark: simulated seconds per wall second of physics plus a 50 Hz control
loop, with a full tifton bush in the scene and with the arm alone; rendering rates per camera.

    python bench/sim.py [--seconds 30] [--seed 0] [--json OUT]

The control loop is what the harvest controller does each tick: read the joint state,
decide, command; here it sends the arm to a new random target whenever it arrives.
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np

import clasp_cli  # noqa: F401  (first: it selects headless rendering before mujoco loads)
from clasp_cli.robot import load_robot
from clasp_cli.sim.adapters import SimArm, SimCamera, SimClock
from clasp_cli.sim.mjcf import robot_mjcf
from clasp_cli.sim.world import CONTROL_HZ, SimWorld
from clasp_cli.site import load_site


def control_loop(world: SimWorld, seconds: float, seed: int) -> float:
    arm, clock = SimArm(world), SimClock(world)
    lo, hi = world.robot.limits
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    end = clock.now() + seconds
    while clock.now() < end:
        state = arm.state()
        if not state.moving:
            arm.command(lo + (hi - lo) * rng.random(6))
        clock.sleep_until(clock.now() + 1.0 / CONTROL_HZ)
    return seconds / (time.perf_counter() - t0)


def arm_only_loop(robot, seconds: float) -> float:
    """The same physics and actuators without the field: MuJoCo stepping the arm alone."""
    m = mujoco.MjModel.from_xml_string(robot_mjcf(robot.model))
    d = mujoco.MjData(m)
    steps = int(round(1.0 / (CONTROL_HZ * m.opt.timestep)))
    t0 = time.perf_counter()
    for k in range(int(seconds * CONTROL_HZ)):
        d.ctrl[:6] = np.sin(0.1 * k)
        mujoco.mj_step(m, d, nstep=steps)
    return seconds / (time.perf_counter() - t0)


def render_rates(world: SimWorld, frames: int) -> dict:
    out = {}
    for name in ("global", "eye_in_hand"):
        cam = SimCamera(world, name)
        try:
            cam.renderer._render("rgb")  # warm-up
            t0 = time.perf_counter()
            for _ in range(frames):
                cam.renderer._render("rgb")
            rgb_fps = frames / (time.perf_counter() - t0)
            t0 = time.perf_counter()
            for _ in range(frames):
                cam.grab()
            grab_fps = frames / (time.perf_counter() - t0)
        finally:
            cam.close()
        i = cam.intrinsics()
        out[name] = {"resolution": f"{i.width}x{i.height}", "rgb_fps": rgb_fps, "rgb_depth_seg_labels_fps": grab_fps}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=30.0, help="Simulated seconds of control.")
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    robot, site = load_robot(), load_site("tifton")
    world = SimWorld(robot, site, args.seed)
    result = {
        "geoms_in_scene": int(world.model.ngeom),
        "realtime_factor_full_bush": control_loop(world, args.seconds, args.seed),
        "realtime_factor_arm_only": arm_only_loop(robot, args.seconds),
        "render": render_rates(world, args.frames),
    }
    print(
        f"physics + 50 Hz control, full bush ({result['geoms_in_scene']} geoms): "
        f"x{result['realtime_factor_full_bush']:.1f} real time"
    )
    print(f"physics alone, arm only: x{result['realtime_factor_arm_only']:.1f} real time")
    for name, r in result["render"].items():
        print(
            f"{name} {r['resolution']}: {r['rgb_fps']:.2f} RGB frames/s, {r['rgb_depth_seg_labels_fps']:.2f} "
            f"full frames/s (RGB + depth + segmentation + labels)"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
