"""Simulator benchmark: simulated seconds per wall second of physics plus a 50 Hz control
loop, with a full tifton stop in the scene and with the arm alone; frame rates of each camera
at the size perception reads. With `--against REV`, the same script then runs on the project
at an earlier commit (bench/peer.py), one after the other on this machine.

    python bench/sim.py [--seconds 30] [--seed 0] [--json OUT] [--against 333e828]

The control loop is what the harvest controller does each tick: read the joint state,
decide, command; here it sends the arm to a new random target whenever it arrives.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# isort: off
import clasp_cli  # noqa: F401  (before mujoco: it selects headless rendering)
import mujoco

# isort: on
from clasp_cli.robot import load_robot
from clasp_cli.sim.adapters import SimArm, SimCamera, SimClock
from clasp_cli.sim.mjcf import robot_mjcf
from clasp_cli.sim.snapshot import scan_configuration
from clasp_cli.sim.world import CONTROL_HZ, SimWorld
from clasp_cli.site import load_site

# The D435 renders at half its 1280 x 720 for perception (backends/sim_field.py's EYE_SCALE,
# harvest/backends.py's before the backend registry): the bench runs on earlier commits too.
EYE_SCALE = 0.5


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
    """Frames per second of each camera at the size perception reads, the arm at the scan pose
    of the stop's first reachable cluster: colour alone, colour and depth (what the harvest's
    detector and clouds take), and with the berry labels too (the oracle and scoring)."""
    q = next(q for c in world.field.clusters if (q := scan_configuration(world.robot, c.centroid)) is not None)
    world.set_configuration(q)
    kinds = {
        "rgb_fps": {"with_depth": False, "with_labels": False},
        "rgb_depth_fps": {"with_depth": True, "with_labels": False},
        "rgb_depth_labels_fps": {"with_depth": True, "with_labels": True},
    }
    out = {}
    for name, scale in (("global", 1.0), ("eye_in_hand", EYE_SCALE)):
        cam = SimCamera(world, name, scale=scale)
        try:
            out[name] = {"resolution": f"{cam.intrinsics().width}x{cam.intrinsics().height}"}
            for kind, flags in kinds.items():
                cam.renderer.grab(cam.rng, **flags)  # warm-up
                t0 = time.perf_counter()
                for _ in range(frames):
                    cam.renderer.grab(cam.rng, **flags)
                out[name][kind] = frames / (time.perf_counter() - t0)
        finally:
            cam.close()
    return out


def measure(seconds: float, frames: int, seed: int) -> dict:
    robot, site = load_robot(), load_site("tifton")
    world = SimWorld(robot, site, seed)
    # the bush had no model of its own before 2026-12-19: one model held everything
    canopy = world.canopy_model.ngeom if hasattr(world, "canopy_model") else 0
    return {
        "geoms_in_scene": int(world.model.ngeom + canopy),
        "geoms_stepped": int(world.model.ngeom),
        "realtime_factor_full_bush": control_loop(world, seconds, seed),
        "realtime_factor_arm_only": arm_only_loop(robot, seconds),
        "render": render_rates(world, frames),
    }


def report(name: str, r: dict) -> None:
    print(
        f"{name}: physics + 50 Hz control, full stop ({r['geoms_in_scene']} geoms, {r['geoms_stepped']} stepped): "
        f"x{r['realtime_factor_full_bush']:.1f} real time; arm alone x{r['realtime_factor_arm_only']:.1f}"
    )
    for cam, f in r["render"].items():
        print(
            f"{name}: {cam} {f['resolution']}: {f['rgb_fps']:.2f} RGB frames/s, {f['rgb_depth_fps']:.2f} with depth, "
            f"{f['rgb_depth_labels_fps']:.2f} with depth and labels"
        )


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=30.0, help="Simulated seconds of control.")
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--against", metavar="REV", help="an earlier commit to run the same benchmark on, after this one")
    ap.add_argument("--label", default="this tree", help=argparse.SUPPRESS)  # the tree's name in the lines printed
    args = ap.parse_args()
    result = {"this tree": measure(args.seconds, args.frames, args.seed)}
    report(args.label, result["this tree"])
    if args.against:
        from peer import peer_environment

        with tempfile.TemporaryDirectory() as tmp, peer_environment(args.against) as env:
            out = Path(tmp) / "peer.json"
            cmd = [sys.executable, __file__, "--seconds", str(args.seconds), "--frames", str(args.frames)]
            cmd += ["--seed", str(args.seed), "--json", str(out), "--label", args.against]
            subprocess.run(cmd, check=True, env=env)
            result[args.against] = json.loads(out.read_text())["this tree"]
        here, peer = result["this tree"], result[args.against]
        print(
            f"physics + control: x{here['realtime_factor_full_bush'] / peer['realtime_factor_full_bush']:.1f} "
            f"{args.against}'s rate; "
            + "; ".join(
                f"{cam} RGB + depth x{here['render'][cam]['rgb_depth_fps'] / peer['render'][cam]['rgb_depth_fps']:.2f}"
                for cam in here["render"]
            )
        )
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
