"""The harvest loop end to end on the simulator: the command, its records, a kill mid-session,
the report, an operator interrupt mid-move and a device that stops answering."""

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest
from click.testing import CliRunner

from clasp_cli.backends import BackendOptions
from clasp_cli.backends.sim import SimBackend
from clasp_cli.cli.main import cli
from clasp_cli.errors import ClaspError
from clasp_cli.harvest.loop import HarvestRun, HarvestSettings
from clasp_cli.harvest.records import SessionRecords, read_session
from clasp_cli.harvest.summary import summarise
from clasp_cli.perception.detector_choice import camera_detectors
from clasp_cli.site import load_site
from conftest import ROOT, assert_figure

KEYS = (
    "clusters_presented",
    "clusters_attempted",
    "clusters_grasped",
    "success_rate",
    "mature_harvested_frac",
    "immature_detached_frac",
    "berries_per_min",
    "berries_per_min_overall",
    "cycle_s_median",
    "cycle_s_mean",
    "motion_s_median",
    "transit_s_median",
    "arm_contacts",
    "max_arm_contact_n",
    "collateral_mature_lost",
    "collateral_immature_lost",
    "collateral_lost_frac",
    "sim_seconds",
    "wall_seconds",
)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    out = tmp_path_factory.mktemp("harvest") / "s"
    res = CliRunner().invoke(
        cli,
        ["harvest", "--site", "tifton", "--seed", "1", "--stops", "1", "--clusters", "2", "--out", str(out), "--json"],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    return out, json.loads(res.stdout)


def test_short_session_reports_and_records(session):
    out, summary = session
    assert all(k in summary for k in KEYS)
    assert 1 <= summary["clusters_presented"] <= 2
    assert summary["clusters_grasped"] <= summary["clusters_attempted"] <= summary["clusters_presented"]
    assert summary["sim_seconds"] > 0
    data = read_session(out)
    assert len(data["clusters"]) == summary["clusters_served"]
    steps = data["transitions"]
    assert steps[0]["source"] == "global_scan" and steps[-1]["target"] == "done"
    for a, b in zip(steps, steps[1:]):
        assert a["target"] == b["source"]  # one unbroken chain of states
    if summary["clusters_attempted"]:
        assert data["gripper_samples"]  # 50 Hz samples of the gripper cycles
        t = np.array([r["t"] for r in data["gripper_samples"] if r["k"] == data["attempts"][0]["k"]])
        assert np.median(np.diff(t)) == pytest.approx(0.02, abs=1e-6)
    for f in ("summary.json", "clusters.csv", "timeline.png", "outcomes.png"):
        assert (out / f).stat().st_size > 0


def test_a_short_session_meets_a_bush_that_pushes_back(session):
    """The gripper goes into the bush to each cluster: the stepped canopy is touched, and what
    the arm met adds up from the cluster rows to the summary."""
    out, summary = session
    rows = read_session(out)["clusters"]
    assert summary["max_arm_contact_n"] > 0
    assert summary["max_arm_contact_n"] == max(r["max_arm_contact_n"] for r in rows)
    assert summary["arm_contacts"] == sum(r["arm_contacts"] for r in rows)
    lost = summary["collateral_mature_lost"] + summary["collateral_immature_lost"]
    assert lost == sum(r["collateral_mature"] + r["collateral_immature"] for r in rows)
    on_presented = sum(r["mature_total"] + r["immature_total"] for r in rows if r["truth_cluster"] is not None)
    assert summary["collateral_lost_frac"] == pytest.approx(lost / on_presented)


def test_a_stop_ends_with_the_arm_stowed_as_its_last_clusters_move_out(session):
    """Before the platform moves on (or the session ends) the arm goes back to its stow: the
    stop's last cluster's move out of the bush, as the retreat is the others', so its time
    runs to the stow's end and the session's simulated time holds it."""
    out, summary = session
    data = read_session(out)
    steps = data["transitions"]
    into = [s for s in steps if s["target"] == "stow"]
    out_of = [s for s in steps if s["source"] == "stow"]
    assert len(into) == len(out_of) == 1 and out_of[0]["outcome"] == "stowed" and out_of[0]["target"] == "next_stop"
    took = out_of[0]["t"] - into[0]["t"]
    assert took > 1.0 and out_of[0]["cause"] == f"in {took:.1f} s"
    last = max(data["clusters"], key=lambda c: c["t_start"])
    assert last["t_end"] == pytest.approx(out_of[0]["t"]) and last["motion_s"] > took
    assert summary["sim_seconds"] >= out_of[0]["t"] - 1e-9


def test_report_re_renders_the_same_figures(session):
    out, summary = session
    for f in ("summary.json", "timeline.png"):
        (out / f).unlink()
    res = CliRunner().invoke(cli, ["harvest", "report", str(out), "--json"], catch_exceptions=False)
    assert res.exit_code == 0
    again = json.loads(res.stdout)
    for k in ("clusters_presented", "clusters_grasped", "mature_harvested", "immature_detached"):
        assert again[k] == summary[k]
    assert_figure(out / "timeline.png")
    assert_figure(out / "outcomes.png")


def test_report_on_something_else_is_one_clear_error(tmp_path):
    (tmp_path / "session.db").write_text("not a database")
    res = CliRunner().invoke(cli, ["harvest", "report", str(tmp_path)])
    assert res.exit_code != 0


def harvest_until_recording(out, transitions=6):
    """A harvest in its own process, once it has recorded `transitions` transitions."""
    env = {**os.environ, "CLASP_ROOT": str(ROOT)}
    args = ["harvest", "--seed", "2", "--stops", "3", "--detector", "oracle", "--out", str(out), "--json"]
    proc = subprocess.Popen(
        [sys.executable, "-c", "from clasp_cli.cli.main import main; main()", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    db = out / "session.db"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.5)
        if db.exists():
            try:
                n = sqlite3.connect(db).execute("SELECT COUNT(*) FROM transitions").fetchone()[0]
            except sqlite3.DatabaseError:
                continue
            if n >= transitions:
                return proc
    proc.kill()
    raise AssertionError("the session ended, or never recorded, before it could be signalled")


def test_the_database_survives_a_kill(tmp_path):
    out = tmp_path / "killed"
    proc = harvest_until_recording(out)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    data = read_session(out)
    assert data["session"]["ended_wall"] is None  # it never ended ...
    walls = []
    for _ in range(2):  # its wall time is what it ran, however often and late it is reported
        res = CliRunner().invoke(cli, ["harvest", "report", str(out), "--json"], catch_exceptions=False)
        walls.append(json.loads(res.stdout)["wall_seconds"])
        time.sleep(1.0)
    assert walls[0] == walls[1] and 0 < walls[0] < 130
    assert len(data["transitions"]) >= 6  # ... and what it recorded is there
    steps = data["transitions"]
    for a, b in zip(steps, steps[1:]):
        assert a["target"] == b["source"]


@pytest.mark.parametrize("signum, code, why", [(signal.SIGTERM, 143, "SIGTERM"), (signal.SIGINT, 130, "Ctrl-C")])
def test_sigterm_and_sigint_end_in_the_safe_stop_and_say_so(tmp_path, signum, code, why):
    """timeout, systemd and container runtimes send SIGTERM: the harvest used to die at once,
    with no safe stop and the session never ended in its records."""
    out = tmp_path / "stopped"
    proc = harvest_until_recording(out)
    proc.send_signal(signum)
    assert proc.wait(timeout=60) == code
    data = read_session(out)
    assert data["session"]["ended_wall"] is not None
    last = data["transitions"][-2:]
    assert [t["target"] for t in last] == ["safe_stop", "done"]
    assert last[0]["outcome"] == "interrupt" and why in last[0]["cause"]
    assert json.loads(data["session"]["summary"])["interrupted"] == last[0]["cause"]


class InterruptingArm:
    """The simulator's arm, with an operator's Ctrl-C arriving during the n-th move."""

    def __init__(self, arm, at_move, exc):
        self.arm, self.at_move, self.exc, self.moves = arm, at_move, exc, 0
        self.stopped = False
        self.closed = False  # the stop's devices were closed
        self.stopped_while_open = False

    def state(self):
        return self.arm.state()

    def command(self, q):
        return self.arm.command(q)

    def follow(self, times, path):
        self.moves += 1
        self.arm.follow(times, path)
        if self.moves == self.at_move:
            raise self.exc

    def stop(self):
        self.stopped = True
        self.stopped_while_open = self.stopped_while_open or not self.closed
        self.arm.stop()


class Backend(SimBackend):
    def __init__(self, robot, site, exc, at_move=2):
        super().__init__(robot, site, BackendOptions(seed=1))
        self.exc, self.at_move, self.arms = exc, at_move, []

    def open_stop(self, stop):
        dev = super().open_stop(stop)
        arm = dev.arm = InterruptingArm(dev.arm, self.at_move, self.exc)
        close = dev.close

        def closing():
            arm.closed = True
            close()

        dev.close = closing
        self.arms.append(arm)
        return dev


@pytest.mark.parametrize("exc, expected", [(KeyboardInterrupt(), "interrupt"), (ClaspError("bus silent"), "fault")])
def test_interrupt_or_fault_mid_move_ends_in_a_safe_stop_with_records(robot, tmp_path, exc, expected):
    site = load_site("tifton")
    backend = Backend(robot, site, exc)
    records = SessionRecords(tmp_path / "session.db")
    records.begin("t", "tifton", "sim", 1, {}, time.time())
    run = HarvestRun(robot, site, backend, camera_detectors("oracle", site, 1), records, HarvestSettings(stops=1))
    if expected == "fault":
        with pytest.raises(ClaspError, match="bus silent"):
            run.run()
    else:
        run.run()
    assert backend.arms[0].stopped_while_open  # the arm was held before its devices closed
    records.close()
    steps = read_session(tmp_path)["transitions"]
    assert [s["target"] for s in steps[-2:]] == ["safe_stop", "done"]
    assert steps[-2]["outcome"] == expected


@pytest.mark.parametrize("exc, expected", [(KeyboardInterrupt(), "interrupt"), (ClaspError("bus silent"), "fault")])
def test_an_interrupt_or_fault_while_the_arm_stows_keeps_the_stops_last_cluster(robot, tmp_path, exc, expected):
    """The stow ends a stop's last cluster, whose row is written once the stow is done: a
    Ctrl-C or a fault on the move to the stow still ends in the safe stop with the arm held,
    and that cluster's row is recorded."""
    site = load_site("tifton")
    backend = Backend(robot, site, exc, at_move=10**6)
    stowed = robot.stowed

    def open_stop(stop, parent=backend.open_stop):
        dev = parent(stop)
        arm, follow = dev.arm, dev.arm.follow

        def follow_to_the_stow(times, path):
            follow(times, path)
            if np.allclose(np.asarray(path)[-1], stowed):
                raise exc

        arm.follow = follow_to_the_stow
        return dev

    backend.open_stop = open_stop
    records = SessionRecords(tmp_path / "session.db")
    records.begin("t", "tifton", "sim", 1, {}, time.time())
    settings = HarvestSettings(stops=1, clusters=1)
    run = HarvestRun(robot, site, backend, camera_detectors("oracle", site, 1), records, settings)
    if expected == "fault":
        with pytest.raises(ClaspError, match="bus silent"):
            run.run()
    else:
        run.run()
    assert backend.arms[0].stopped_while_open
    records.close()
    data = read_session(tmp_path)
    steps = data["transitions"]
    assert [s["target"] for s in steps[-3:]] == ["stow", "safe_stop", "done"]
    assert steps[-2]["outcome"] == expected
    assert len(data["clusters"]) == 1 and data["clusters"][0]["t_end"] >= steps[-3]["t"]


@pytest.mark.parametrize("seed", [1, 3])
def test_a_session_on_emulated_devices(tmp_path, seed):
    """The same loop through the real drivers: the stepper firmware in simavr, the Dynamixel
    chain on a pseudo-terminal (the field's gripper physics behind the fingers), wall time.
    Run twice, on two fields: a false stall or watchdog (a torn encoder reading did it now and
    then) would stop a session here."""
    out = tmp_path / "em"
    res = CliRunner().invoke(
        cli,
        [
            "harvest",
            "--backend",
            "emulated",
            "--seed",
            str(seed),
            "--stops",
            "1",
            "--clusters",
            "1",
            "--detector",
            "oracle",
            "--out",
            str(out),
            "--json",
        ],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    assert s["clusters_presented"] == 1 and s["clusters_attempted"] == 1
    assert s["wall_seconds"] >= s["sim_seconds"] * 0.9  # devices in real time
    steps = read_session(out)["transitions"]
    assert any(t["target"] == "grasp" for t in steps) and steps[-1]["target"] == "done"


def test_the_robot_backend_brings_the_arm_up_on_its_two_ports(robot):
    """HardwareBackend on the emulators' ports: the same bring-up as on the robot (stepper
    controller, Dynamixel bus), no camera asked for, and a safe close."""
    from clasp_cli.backends.hw import HardwareBackend
    from clasp_cli.devices.hw.stepper_link import stepper_axes
    from clasp_cli.sim.adapters import SimGripper
    from clasp_cli.sim.emulators.gripper_servos import robot_chain
    from clasp_cli.sim.emulators.stepper_board import StepperBoard
    from clasp_cli.sim.world import SimWorld

    site = load_site("lab")
    axes = sorted(stepper_axes(robot.model), key=lambda a: a.axis)
    board = StepperBoard(tuple(a.steps_per_rev for a in axes))
    chain = robot_chain(robot.model, SimGripper(SimWorld(robot, site, 0)), lambda dt: None)
    try:
        dev = HardwareBackend(robot, site, BackendOptions(steppers=board.port, port=chain.port)).open_stop(
            0, cameras=()
        )
        try:
            s = dev.arm.state()
            assert s.q.shape == (6,) and np.all(np.abs(s.q) < 1e-2) and not s.faults
            assert dev.eye_camera is None and dev.global_camera is None
            assert dev.vision_count is None  # the harvest counts with the detector on D435 frames
        finally:
            dev.close()
    finally:
        chain.close()
        board.close()


def test_two_runs_on_one_out_folder_do_not_mix(tmp_path):
    """With --out D given to two sessions at once, both exited 0 and D's summary was the last
    one's: the folder is now locked by the first, and the second gets one clear line."""
    from clasp_cli.cli.runs import new_run_dir
    from clasp_cli.errors import InputError

    out = tmp_path / "shared"
    proc = harvest_until_recording(out, transitions=2)
    try:
        with pytest.raises(InputError, match=r"being written by another run \(pid \d+\)"):
            new_run_dir("harvest", str(out), None, {"name": None})
    finally:
        proc.kill()
        proc.wait()
    assert new_run_dir("harvest", str(out), None, {"name": None}) == out  # free once that run has ended


@pytest.mark.parametrize("name", ["../../x", "/abs", "a/b", ".."])
def test_a_run_name_is_a_name_not_a_path(tmp_path, name):
    res = CliRunner().invoke(cli, ["sim", "field", "--name", name, "--json"])
    assert res.exit_code != 0 and "a run name is a name" in str(res.exception)
    assert not (ROOT / "runs" / "sim" / name).exists() or name == ".."


def test_report_reads_a_folder_whose_path_holds_url_characters(session, tmp_path):
    import shutil

    odd = tmp_path / "run #1?x"
    shutil.copytree(session[0], odd)
    res = CliRunner().invoke(cli, ["harvest", "report", str(odd), "--json"], catch_exceptions=False)
    assert res.exit_code == 0 and json.loads(res.stdout)["clusters_served"] >= 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run #1?x"]  # no stray file beside it


def test_coverage_counts_what_the_bush_kept(tmp_path, robot):
    """A grower's figure beside the success rate: of the true clusters within the arm's reach
    at a stop the robot finished, how many no candidate presented, and what share of their
    mature berries came off; recounted here from the seed's field and the reach map."""
    from clasp_cli.planning.reach import reach_map
    from clasp_cli.sim.field import generate_field

    out = tmp_path / "c"
    args = ["harvest", "--seed", "2", "--stops", "1", "--detector", "oracle", "--out", str(out), "--json"]
    res = CliRunner().invoke(cli, args, catch_exceptions=False)
    summary = json.loads(res.stdout)
    rows = read_session(out)["coverage"]
    assert [r["stop"] for r in rows] == [0]  # the one stop, finished
    field = generate_field(load_site("tifton"), 2, 0)
    inside = reach_map(robot.model).contains(np.array([c.centroid for c in field.clusters]))
    mature = sum(field.berries[b].mature for c, ok in zip(field.clusters, inside) if ok for b in c.berries)
    assert summary["clusters_in_reach"] == int(inside.sum()) > 0 and summary["mature_in_reach"] == mature > 0
    presented_inside = summary["clusters_in_reach"] - summary["clusters_missed"]
    assert 0 <= presented_inside <= summary["clusters_presented"]
    assert summary["mature_coverage_frac"] == summary["mature_harvested_in_reach"] / mature
    assert 0 < summary["mature_coverage_frac"] < 1  # some came off; the hidden clusters' did not
    assert_figure(out / "outcomes.png")


def older_database(session, tmp_path, change: str):
    """A copy of the session's database as an earlier version wrote it (`change`: the SQL that
    takes away what it lacked)."""
    old = tmp_path / "old.db"
    shutil.copy(session[0] / "session.db", old)
    db = sqlite3.connect(old)
    db.execute(change)
    db.commit()
    db.close()
    return old


def test_a_database_from_before_coverage_reads_without_it(session, tmp_path):
    old = older_database(session, tmp_path, "DROP TABLE coverage")
    assert read_session(old)["coverage"] == []
    assert summarise([], 1.0, 1.0, 1, coverage=read_session(old)["coverage"])["mature_coverage_frac"] is None


def test_fast_motion_goes_on_from_cluster_to_cluster_and_staged_returns_to_the_scan_pose(session, tmp_path):
    """The same stop with `--motion staged`: SPEC 5.3 as written returns to the scan pose after
    every cluster and moves for longer; the fast session (the default) goes on from each
    cluster's approach pose to the next one's scan pose, its clusters take less time outside
    their grips, and its phases add up to no more than each cluster's time (moves between
    looks are motion, not perception)."""
    fast_out, fast = session
    out = tmp_path / "staged"
    args = ["harvest", "--site", "tifton", "--seed", "1", "--stops", "1", "--clusters", "2", "--motion", "staged"]
    res = CliRunner().invoke(cli, [*args, "--out", str(out), "--json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    staged = json.loads(res.stdout)
    assert fast["motion_s_median"] < staged["motion_s_median"]

    def outside_the_grip(folder):  # a grip's length is the cluster's physics, not the motion's
        return np.median([c["t_end"] - c["t_start"] - c["gripping_s"] for c in read_session(folder)["clusters"]])

    assert outside_the_grip(fast_out) < outside_the_grip(out)

    def retreats(folder):
        return [t["cause"] for t in read_session(folder)["transitions"] if t["source"] == "retreat"]

    going_on = "on from the approach pose to the next cluster's scan pose"
    assert going_on not in retreats(out)
    fast_retreats = retreats(fast_out)
    if len(fast_retreats) > 1:
        assert all(c == going_on for c in fast_retreats[:-1])
    assert fast_retreats[-1] == "on from the approach pose to the stow"
    for c in read_session(fast_out)["clusters"]:
        phases = c["perception_s"] + c["motion_s"] + c["gripping_s"]
        assert 0 < c["transit_s"] <= c["motion_s"] and phases <= c["t_end"] - c["t_start"] + 1e-6


def test_an_unknown_motion_is_refused_before_anything_runs(tmp_path):
    res = CliRunner().invoke(cli, ["harvest", "--motion", "teleport", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "--motion" in res.output
    assert not (tmp_path / "x").exists()


def test_an_aware_session_maps_the_bush_and_counts_its_replanned_approaches(tmp_path):
    """The same short session with the collision-aware planner: it runs end to end on the
    stop's canopy map, and its blocked approaches planned anew add up from the rows."""
    out = tmp_path / "aware"
    args = ["harvest", "--site", "tifton", "--seed", "1", "--stops", "1", "--clusters", "2", "--planner", "aware"]
    res = CliRunner().invoke(cli, [*args, "--out", str(out), "--json"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    rows = read_session(out)["clusters"]
    assert summary["approach_replans"] == sum(r["approach_replans"] for r in rows)
    assert all(r["approach_replans"] <= 1 for r in rows)  # once at most, then a reason
    blocked_again = [r for r in rows if r["approach_replans"] and r["reason"].startswith("approach blocked")]
    assert all("; replanned: " in r["reason"] for r in blocked_again)  # both tries, each with how far short


def test_a_database_from_before_the_bush_pushed_back_reads_without_its_figures(session, tmp_path):
    old = older_database(session, tmp_path, "ALTER TABLE clusters DROP COLUMN arm_contacts")
    assert all(c["arm_contacts"] is None for c in read_session(old)["clusters"])
    assert summarise(read_session(old)["clusters"], 1.0, 1.0, 1)["collateral_lost_frac"] is None


def test_a_database_from_before_transit_times_reads_and_takes_them(session, tmp_path):
    old = older_database(session, tmp_path, "ALTER TABLE clusters DROP COLUMN transit_s")
    assert all(c["transit_s"] is None for c in read_session(old)["clusters"])
    assert summarise(read_session(old)["clusters"], 1.0, 1.0, 1)["transit_s_median"] is None
    SessionRecords(old).db.close()  # opened for writing, it gains the column
    assert "transit_s" in {r[1] for r in sqlite3.connect(old).execute("PRAGMA table_info(clusters)")}
