"""The harvest state machine, motion staging and cluster tracking on constructed inputs."""

import numpy as np
import pytest

from clasp_cli.control.harvest import PERCEPTION_TABLE, TABLE, TO_SAFE_STOP, HarvestMachine, Outcome, Phase
from clasp_cli.errors import ClaspError, InputError
from clasp_cli.perception.local_stage import LocalCluster, shape_from_views
from clasp_cli.perception.tracking import ClusterTracker
from clasp_cli.planning.motion import staged_move, trapezoid_time


def drive(outcomes):
    m = HarvestMachine()
    for k, o in enumerate(outcomes):
        m.report(float(k), o, f"cause {k}")
    return m


def test_a_full_cluster_cycle_and_every_state_reachable():
    m = drive(
        [
            "candidates",
            "scan poses",
            "next",
            "arrived",
            "nothing seen",
            "cluster seen",
            "estimated",
            "planned",
            "at harvest pose",
            "contact",
            "terminated",
            "inspected",
            "at scan pose",
            "none left",
            "stowed",
            "no more stops",
        ]
    )
    assert m.finished
    assert [s.target for s in m.steps][-4:] == [Phase.NEXT_CLUSTER, Phase.STOW, Phase.NEXT_STOP, Phase.DONE]
    assert all(s.cause for s in m.steps)  # every transition logged with its cause
    reachable = {Phase.GLOBAL_SCAN} | set(TABLE.values()) | {Phase.SAFE_STOP}
    assert reachable == set(Phase)


@pytest.mark.parametrize("state", [s for s in Phase if s not in (Phase.DONE, Phase.SAFE_STOP)])
@pytest.mark.parametrize("outcome", TO_SAFE_STOP)
def test_safe_stop_from_every_state(state, outcome):
    m = HarvestMachine()
    m.state = state
    assert m.report(1.0, outcome, "servo 5 overload") == Phase.SAFE_STOP
    assert "servo 5" in m.stop_cause
    assert m.report(2.0, "safe") == Phase.DONE


def test_unknown_outcomes_and_reports_after_the_end_are_errors():
    m = HarvestMachine()
    with pytest.raises(ClaspError, match="no transition"):
        m.report(0.0, Outcome.ARRIVED)  # not an outcome of the global scan
    with pytest.raises(ClaspError, match="not an outcome"):
        m.report(0.0, "candidatez")
    m = drive(["no candidates", "no more stops"])
    with pytest.raises(ClaspError, match="ended"):
        m.report(3.0, "candidates")


def test_failed_grasp_and_blocked_approach_retreat_to_the_scan_pose():
    m = drive(
        [
            "candidates",
            "scan poses",
            "next",
            "arrived",
            "cluster seen",
            "estimated",
            "planned",
            "at harvest pose",
            "no contact",
        ]
    )
    assert m.state == Phase.RETREAT
    m = drive(["candidates", "scan poses", "next", "arrived", "cluster seen", "estimated", "planned", "blocked"])
    assert m.state == Phase.RETREAT


LIMITS = (
    np.radians([-90, -15, 0, -30, -60, -45]) * [1, 1, 0, 1, 1, 1],
    np.array([1.13, 1.57, 0.396, 0.52, 0.35, 0.79]),
)
VMAX = np.array([0.52, 0.35, 0.15, 2.1, 2.1, 2.1])
AMAX = np.array([1.05, 0.7, 0.4, 7.0, 7.0, 7.0])


def test_staged_move_retracts_first_extends_last_and_stays_in_limits():
    lo, hi = LIMITS
    a = np.array([0.2, 1.0, 0.30, 0.1, -0.2, 0.3])
    b = np.array([-0.5, 1.3, 0.25, -0.2, 0.1, -0.4])
    traj = staged_move(a, b, VMAX, AMAX, lo, hi)
    p = traj.path
    assert np.allclose(p[0], a) and np.allclose(p[-1], b)
    assert np.all(p >= lo - 1e-12) and np.all(p <= hi + 1e-12)
    ext_done = np.argmax(np.isclose(p[:, 2], 0.25))  # extension reaches min(start, goal) ...
    first_shoulder = np.argmax(np.abs(p[:, 0] - a[0]) > 1e-9)
    assert ext_done <= first_shoulder  # ... before the shoulder moves
    wrist_start = np.argmax(np.abs(p[:, 3:] - a[3:]).max(axis=1) > 1e-9)
    shoulder_end = np.argmax(np.all(np.isclose(p[:, :2], b[:2]), axis=1))
    assert shoulder_end <= wrist_start  # then the wrist
    v = np.diff(p, axis=0) / np.diff(traj.times)[:, None]
    assert np.all(np.abs(v) <= VMAX * 1.02)  # trapezoids within the speed limits
    dt = np.diff(traj.times)
    assert np.all(dt > 0)


def test_trapezoid_times_triangle_and_plateau():
    assert trapezoid_time(0.0, 1.0, 1.0) == 0.0
    assert trapezoid_time(0.25, 1.0, 1.0) == pytest.approx(1.0)  # triangular: 2 sqrt(d/a)
    assert trapezoid_time(3.0, 1.0, 1.0) == pytest.approx(4.0)  # d/v + v/a


def test_staged_move_rejects_goals_outside_limits():
    lo, hi = LIMITS
    with pytest.raises(InputError, match="outside the joint limits"):
        staged_move(np.zeros(6), np.array([0, 0, 0.5, 0, 0, 0]), VMAX, AMAX, lo, hi)


def seen_from(centres, camera):
    """A frame's cluster as the local stage makes it: berry centres seen from a camera position."""
    centres, camera = np.asarray(centres, float), np.asarray(camera, float)
    return LocalCluster(
        shape_from_views(centres, np.broadcast_to(camera, centres.shape), 0.015), (), centres, camera, 0.015
    )


def ring_cluster(centre, rings=6, per_ring=4, radius=0.008, pitch=0.012):
    """Berry centres on rings about a vertical stem, as the simulator hangs them; their mean is `centre`."""
    pts = [
        [radius * np.cos(a), radius * np.sin(a), -pitch * k]
        for k in range(rings)
        for a in np.linspace(0, 2 * np.pi, per_ring, endpoint=False) + 0.7 * k
    ]
    pts = np.array(pts)
    return pts - pts.mean(axis=0) + centre


def test_tracking_associates_by_distance():
    tr = ClusterTracker()
    a, b = np.array([1.0, 0.0, 0.6]), np.array([1.0, 0.2, 0.6])
    cam = np.array([0.86, 0.0, 0.6])
    A, B = ring_cluster(a), ring_cluster(b)
    tr.update([seen_from(A, cam), seen_from(B, cam)])
    tr.update([seen_from(B + 0.005, cam), seen_from(A + 0.004, cam)])  # order swapped
    tr.update([seen_from(A - 0.003, cam)])
    assert len(tr.tracks) == 2
    near_a = tr.nearest(a)
    assert near_a.frames == 3 and np.linalg.norm(near_a.centroid - near_a.seen[0].shape.centroid) < 0.005
    tr.update([seen_from(A + [0.2, 0, 0], cam)])  # far from both: a new track
    assert len(tr.tracks) == 3
    assert tr.nearest(a, min_frames=4) is None


def test_looks_from_the_sides_fuse_into_a_truer_cluster():
    """A scan pose sees the front of the cluster's upper half (leaves hide the rest); looks from
    25 deg either side see the front of every ring. The track's estimate, made from the union of
    the views' clouds, lies nearer the true centre than the scan pose's alone, and its axis
    stays vertical."""
    truth = np.array([1.0, 0.0, 0.6])
    berries = ring_cluster(truth)

    def camera(yaw_deg):
        y = np.radians(yaw_deg)
        return truth - 0.14 * np.array([np.cos(y), np.sin(y), 0.0])

    def front(cam, rows=slice(None)):
        towards = (cam - truth) / np.linalg.norm(cam - truth)
        pick = (berries - truth) @ towards > 0
        pick[np.arange(len(berries)) // 4 >= (rows.stop or 99)] = False
        return berries[pick]

    scan_view = seen_from(front(camera(0), slice(0, 3)), camera(0))
    tr = ClusterTracker()
    tr.update([scan_view])
    alone = tr.tracks[0].estimate()
    for yaw in (25, -25):
        tr.update([seen_from(front(camera(yaw)), camera(yaw))])
    assert len(tr.tracks) == 1 and tr.tracks[0].frames == 3
    fused = tr.tracks[0].estimate()
    err_alone, err_fused = np.linalg.norm(alone.centroid - truth), np.linalg.norm(fused.centroid - truth)
    assert err_alone > 0.012 and err_fused < err_alone / 2
    assert abs(fused.axis[2]) > 0.95


def test_on_the_robot_the_vision_check_counts_mature_detections_and_every_served_cluster_is_presented():
    from clasp_cli.harvest.scanning import mature_in_view
    from clasp_cli.harvest.summary import summarise
    from clasp_cli.perception.detections import CLASSES, Detection

    class Camera:
        grabs = 0

        def grab(self):
            Camera.grabs += 1
            return "frame"

    class Detector:
        def detect(self, frame):
            assert frame == "frame"
            m, i = CLASSES.index("mature"), CLASSES.index("immature")
            return [
                Detection((0, 0, 9, 9), m, 0.9),
                Detection((20, 0, 29, 9), i, 0.8),
                Detection((40, 0, 49, 9), m, 0.7),
            ]

    assert mature_in_view(Camera(), Detector()) == 2 and Camera.grabs == 1
    row = dict(
        truth_cluster=None,
        outcome="grasped",
        reason="",
        mature_total=0,
        mature_harvested=0,
        immature_total=0,
        immature_detached=0,
        gripping_s=10.0,
        t_start=0.0,
        t_end=30.0,
        perception_s=1.0,
        motion_s=5.0,
        centroid_err_mm=None,
        axis_err_deg=None,
    )
    failed = {**row, "outcome": "failed", "reason": "no bilateral contact (empty)"}
    robot = summarise([row, failed], 60.0, 60.0, 1, has_truth=False)
    assert robot["clusters_presented"] == 2 and robot["success_rate"] == 0.5
    sim = summarise([row, failed], 60.0, 60.0, 1)  # the simulator matched neither to a cluster: spurious
    assert sim["clusters_presented"] == 0 and sim["spurious_candidates"] == 2


class ScriptedEye:
    """An eye-in-hand camera and detector whose frames' clusters are scripted (one list per grab)."""

    def __init__(self, monkeypatch, script):
        import clasp_cli.harvest.scanning as scanning

        self.script, self.grabs = list(script), 0
        monkeypatch.setattr(
            scanning, "local_clusters", lambda frame, dets: self.script[min(frame, len(self.script) - 1)]
        )

    def grab(self):
        self.grabs += 1
        return self.grabs - 1

    def detect(self, frame):
        return []


def test_a_look_stops_at_the_first_frame_that_sees_the_region_and_tries_several_before_giving_up(monkeypatch):
    from clasp_cli.harvest.scanning import LOCAL_FRAMES, local_look

    p = np.array([1.0, 0.0, 0.6])
    cam = np.array([0.86, 0.0, 0.6])
    eye = ScriptedEye(monkeypatch, [[], [seen_from(ring_cluster(p), cam)]])
    look = local_look(eye, eye, p)
    assert len(look.frames) == 2 and look.cluster_near(p) is not None
    eye = ScriptedEye(monkeypatch, [[seen_from(ring_cluster(p + [0.3, 0, 0]), cam)]])  # a cluster, but elsewhere
    look = local_look(eye, eye, p)
    assert len(look.frames) == LOCAL_FRAMES and look.cluster_near(p) is None


def test_side_looks_leave_out_poses_out_of_reach_and_keep_the_estimate_without_them(monkeypatch):
    from types import SimpleNamespace

    import clasp_cli.harvest.scanning as scanning

    p = np.array([1.0, 0.0, 0.6])
    cam = np.array([0.86, 0.0, 0.6])
    eye = ScriptedEye(monkeypatch, [[seen_from(ring_cluster(p), cam)], [seen_from(ring_cluster(p) + 0.002, cam)]])
    look = scanning.local_look(eye, eye, p)
    first = look.cluster_near(p)
    monkeypatch.setattr(scanning, "natural_roll", lambda robot: 0.0)
    reach = {"ok": False}
    robot = SimpleNamespace(
        ik=lambda target, q0, mode: SimpleNamespace(position_error_m=0.0 if reach["ok"] else 0.05, q=np.zeros(6))
    )
    moves = []
    shape, taken = scanning.side_looks(robot, moves.append, lambda: np.zeros(6), eye, eye, look, first)
    assert taken == 0 and not moves and shape is first and len(look.frames) == 1
    reach["ok"] = True
    shape, taken = scanning.side_looks(robot, moves.append, lambda: np.zeros(6), eye, eye, look, first)
    assert taken == len(scanning.SIDE_LOOK_YAW_DEG) == len(moves)
    assert len(look.frames) == 1 + taken * scanning.SIDE_LOOK_FRAMES and look.track_near(p).frames == 1 + taken


def test_outcomes_are_an_enum_whose_words_the_records_keep():
    m = HarvestMachine()
    m.report(0.0, Outcome.CANDIDATES, "3 regions")
    assert m.steps[-1].outcome is Outcome.CANDIDATES and m.steps[-1].outcome.value == "candidates"
    assert {o for _, o in TABLE} | set(TO_SAFE_STOP) == set(Outcome)  # every outcome leads somewhere


def test_perception_ends_each_cluster_with_its_plan():
    m = HarvestMachine(PERCEPTION_TABLE)
    for o in (Outcome.CANDIDATES, Outcome.SCAN_POSES, Outcome.NEXT, Outcome.ARRIVED, Outcome.SEEN, Outcome.ESTIMATED):
        m.report(0.0, o)
    assert m.report(0.0, Outcome.PLANNED) == Phase.NEXT_CLUSTER
    assert HarvestMachine().table[(Phase.PLAN_GRASP, Outcome.PLANNED)] == Phase.APPROACH


class LeanedOnArm:
    """An Arm port that goes where it is sent, but for its extension (joint 3), which something
    in the bush holds `held_m` short of each trajectory's last sample; a clock that sleeping
    moves on."""

    def __init__(self, q, held_m: float):
        self.q, self.held_m, self.t = np.asarray(q, float), held_m, 0.0

    def now(self):
        return self.t

    def sleep_until(self, t):
        self.t = max(self.t, t)

    def follow(self, times, path):
        self.q = np.array(path[-1], float)
        self.q[2] -= self.held_m

    def state(self):
        from clasp_cli.devices.ports import JointState

        return JointState(self.t, self.q.copy(), np.zeros(6), moving=False)

    def stop(self):
        pass


@pytest.mark.parametrize("held_mm, at_pose", [(0.0, True), (4.0, True), (25.0, False)])
def test_an_arm_held_a_few_millimetres_short_is_at_the_harvest_pose_and_one_held_far_short_is_blocked(
    robot, tifton, held_mm, at_pose
):
    """A cane leaning on the boom holds the extension past the mover's 2 mm arrival tolerance
    (ARRIVAL_TOL_M) with the gripper still round the cluster: the approach goes on to the
    grasp. Held farther than POSE_TOL_M (10 mm), the approach is blocked, with how far short."""
    from types import SimpleNamespace

    from clasp_cli.harvest.arm_moves import ARRIVAL_TOL_M
    from clasp_cli.harvest.flow import POSE_TOL_M, ClusterOutcome, ClusterWork, HarvestFlow, HarvestSettings

    assert ARRIVAL_TOL_M * 1000 < 4.0 < POSE_TOL_M * 1000 < 25.0  # the cases lie either side of each
    q_harvest = np.array([0.1, 0.3, 0.25, 0.0, -0.3, 0.0])
    q_approach = q_harvest - [0, 0, 0.08, 0, 0, 0]
    flow = HarvestFlow(robot, tifton, None, None, HarvestSettings(planner="straight"), [])
    arm = LeanedOnArm(q_approach, held_mm / 1000)
    flow.dev = SimpleNamespace(arm=arm, clock=arm)
    flow.work = ClusterWork(0, 0, np.zeros(3), q_approach, ClusterOutcome(0, 0, [0, 0, 0], None))
    flow.work.plan = SimpleNamespace(q_approach=q_approach, q_harvest=q_harvest)
    outcome, reason = flow.approach()
    if at_pose:
        assert outcome is Outcome.AT_HARVEST_POSE and flow.work.out.outcome == "skipped"
    else:
        assert outcome is Outcome.BLOCKED and reason == "approach blocked (25 mm short)"


@pytest.mark.parametrize("held_mm", [0.0, 25.0])
def test_an_arm_held_short_of_its_scan_pose_skips_the_cluster_with_how_far_short(robot, tifton, held_mm):
    """Held farther than POSE_TOL_M short of the scan pose, the cluster is skipped and its
    reason says by how much (what a reader needs to tell a cane from a near miss)."""
    from types import SimpleNamespace

    from clasp_cli.harvest.flow import ClusterOutcome, ClusterWork, HarvestFlow, HarvestSettings

    q_scan = np.array([0.1, 0.3, 0.25, 0.0, -0.3, 0.0])
    flow = HarvestFlow(robot, tifton, None, None, HarvestSettings(), [])
    arm = LeanedOnArm(q_scan - [0.2, 0.1, 0.1, 0, 0, 0], held_mm / 1000)
    flow.dev = SimpleNamespace(arm=arm, clock=arm)
    flow.work = ClusterWork(0, 0, np.zeros(3), q_scan, ClusterOutcome(0, 0, [0, 0, 0], None))
    outcome, _ = flow.move_to_scan()
    if held_mm:
        assert outcome is Outcome.BLOCKED and flow.work.out.reason == "scan pose not reached (25 mm short)"
    else:
        assert outcome is Outcome.ARRIVED and flow.work.out.reason == ""


class HookedOnce(LeanedOnArm):
    """Held `held_m` short on its first move only (a cane across a finger, which the way back
    unhooks)."""

    def follow(self, times, path):
        super().follow(times, path)
        self.held_m = 0.0


class HeldTowards(LeanedOnArm):
    """Held `held_m` short of `goal` whichever way it goes there; free elsewhere."""

    goal = None

    def follow(self, times, path):
        self.q = np.array(path[-1], float)
        if np.allclose(self.q, self.goal):
            self.q[2] -= self.held_m


@pytest.mark.parametrize(
    "arm_kind, outcome, says",
    [
        (HookedOnce, Outcome.ARRIVED, "reached withdrawn after a block"),
        (HeldTowards, Outcome.BLOCKED, "the arm did not reach the scan pose; backed out twice"),
        (LeanedOnArm, Outcome.BLOCKED, "the arm did not reach the scan pose; backing out stopped 25 mm short too"),
    ],
)
def test_a_blocked_transit_backs_out_and_tries_once_more_withdrawn(robot, tifton, arm_kind, outcome, says):
    """Whatever stopped the arm short of a scan pose holds on to it: it goes back to where the
    move began, then once more with the extension fully retracted for the swing; blocked again,
    it backs out again before the next cluster. Each says what happened."""
    from types import SimpleNamespace

    from clasp_cli.harvest.flow import ClusterOutcome, ClusterWork, HarvestFlow, HarvestSettings

    q_scan = np.array([0.1, 0.3, 0.25, 0.0, -0.3, 0.0])
    q_start = q_scan - [0.2, 0.1, 0.1, 0, 0, 0]
    flow = HarvestFlow(robot, tifton, None, None, HarvestSettings(), [])
    arm = arm_kind(q_start, 0.025)
    arm.goal = q_scan
    flow.dev = SimpleNamespace(arm=arm, clock=arm)
    flow.work = ClusterWork(0, 0, np.zeros(3), q_scan, ClusterOutcome(0, 0, [0, 0, 0], None))
    got, cause = flow.move_to_scan()
    assert got is outcome and cause.endswith(says)
    if arm_kind is HookedOnce:
        assert np.abs(arm.q - q_scan).max() < 1e-9
    elif arm_kind is HeldTowards:
        assert np.abs(arm.q - q_start).max() < 1e-9  # out of the bush for the next cluster


@pytest.mark.parametrize("arm_kind", [LeanedOnArm, HookedOnce, HeldTowards])
def test_the_arm_stows_before_the_platform_moves_and_a_caught_arm_is_a_fault(robot, tifton, arm_kind):
    """After a stop's last cluster the arm goes to its stow (upright, the extension in: the
    pose every simulated stop opens in), unhooking itself once as a transit does; an arm held
    short of it whichever way it goes is a fault, for the platform must not drive with it out."""
    from types import SimpleNamespace

    from clasp_cli.harvest.flow import HarvestFlow, HarvestSettings

    lo, hi = robot.limits
    assert np.all(robot.stowed == np.zeros(6).clip(lo, hi)) and robot.stowed[2] == lo[2]
    q_out = np.array([0.3, 1.2, 0.25, 0.0, -0.3, 0.0])
    flow = HarvestFlow(robot, tifton, None, None, HarvestSettings(), [])
    arm = arm_kind(q_out, 0.025 if arm_kind is not LeanedOnArm else 0.0)
    arm.goal = robot.stowed
    flow.dev = SimpleNamespace(arm=arm, clock=arm)
    if arm_kind is HeldTowards:
        with pytest.raises(ClaspError, match="held 25 mm short of its stow: free it before the platform moves"):
            flow.stow()
        return
    outcome, cause = flow.stow()
    assert outcome is Outcome.STOWED and cause.startswith("in ")
    np.testing.assert_allclose(arm.q, robot.stowed, atol=1e-9)


@pytest.mark.parametrize("stuck", [False, True])
def test_a_recentring_the_bush_holds_back_is_blocked(robot, tifton, stuck):
    """A re-centring the arm made counts; one the bush held where it was (the arm's TCP not
    moved along x_T by half the shift) is blocked with where it stopped, not taken as done."""
    from types import SimpleNamespace

    from clasp_cli.harvest.flow import ClusterOutcome, ClusterWork, HarvestFlow, HarvestSettings

    class StuckArm(LeanedOnArm):
        def follow(self, times, path):
            pass

    q = np.array([0.1, 0.3, 0.25, 0.0, -0.3, 0.0])
    flow = HarvestFlow(robot, tifton, None, None, HarvestSettings(), [])
    arm = (StuckArm if stuck else LeanedOnArm)(q, 0.0)
    flow.dev = SimpleNamespace(arm=arm, clock=arm)
    flow.work = ClusterWork(0, 0, np.zeros(3), q, ClusterOutcome(0, 0, [0, 0, 0], None), shift_m=0.012)
    outcome, reason = flow.recentre()
    moved = (robot.fk(arm.q)[:3, 3] - robot.fk(q)[:3, 3]) @ robot.fk(q)[:3, 0]
    if stuck:
        assert outcome is Outcome.BLOCKED and reason.endswith("+12 mm along x_T held after +0 mm")
    else:
        assert outcome is Outcome.RECENTRED and abs(moved - 0.012) < 0.002
