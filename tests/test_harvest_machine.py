"""The harvest state machine, motion staging and cluster tracking on constructed inputs."""

import numpy as np
import pytest

from clasp_cli.control.harvest import TABLE, TO_SAFE_STOP, HarvestMachine, Phase
from clasp_cli.errors import ClaspError, InputError
from clasp_cli.perception.geometry import ClusterShape
from clasp_cli.perception.tracking import ClusterTracker
from clasp_cli.planning.motion import staged_move, trapezoid_time


def drive(outcomes):
    m = HarvestMachine()
    for k, o in enumerate(outcomes):
        m.report(float(k), o, f"cause {k}")
    return m


def test_a_full_cluster_cycle_and_every_state_reachable():
    m = drive(["candidates", "scan poses", "next", "arrived", "nothing seen", "cluster seen", "estimated", "planned",
               "at harvest pose", "contact", "terminated", "inspected", "at scan pose", "none left", "no more stops"])
    assert m.finished
    assert [s.target for s in m.steps][-3:] == [Phase.NEXT_CLUSTER, Phase.NEXT_STOP, Phase.DONE]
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
        m.report(0.0, "arrived")       # not an outcome of the global scan
    m = drive(["no candidates", "no more stops"])
    with pytest.raises(ClaspError, match="ended"):
        m.report(3.0, "candidates")


def test_failed_grasp_and_blocked_approach_retreat_to_the_scan_pose():
    m = drive(["candidates", "scan poses", "next", "arrived", "cluster seen", "estimated", "planned", "at harvest pose",
               "no contact"])
    assert m.state == Phase.RETREAT
    m = drive(["candidates", "scan poses", "next", "arrived", "cluster seen", "estimated", "planned", "blocked"])
    assert m.state == Phase.RETREAT


LIMITS = (np.radians([-90, -15, 0, -30, -60, -45]) * [1, 1, 0, 1, 1, 1], np.array([1.13, 1.57, 0.396, 0.52, 0.35, 0.79]))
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
    ext_done = np.argmax(np.isclose(p[:, 2], 0.25))           # extension reaches min(start, goal) ...
    first_shoulder = np.argmax(np.abs(p[:, 0] - a[0]) > 1e-9)
    assert ext_done <= first_shoulder                         # ... before the shoulder moves
    wrist_start = np.argmax(np.abs(p[:, 3:] - a[3:]).max(axis=1) > 1e-9)
    shoulder_end = np.argmax(np.all(np.isclose(p[:, :2], b[:2]), axis=1))
    assert shoulder_end <= wrist_start                        # then the wrist
    v = np.diff(p, axis=0) / np.diff(traj.times)[:, None]
    assert np.all(np.abs(v) <= VMAX * 1.02)                   # trapezoids within the speed limits
    dt = np.diff(traj.times)
    assert np.all(dt > 0)


def test_trapezoid_times_triangle_and_plateau():
    assert trapezoid_time(0.0, 1.0, 1.0) == 0.0
    assert trapezoid_time(0.25, 1.0, 1.0) == pytest.approx(1.0)        # triangular: 2 sqrt(d/a)
    assert trapezoid_time(3.0, 1.0, 1.0) == pytest.approx(4.0)         # d/v + v/a


def test_staged_move_rejects_goals_outside_limits():
    lo, hi = LIMITS
    with pytest.raises(InputError, match="outside the joint limits"):
        staged_move(np.zeros(6), np.array([0, 0, 0.5, 0, 0, 0]), VMAX, AMAX, lo, hi)


def shape(c, axis=(0, 0, -1)):
    return ClusterShape(np.asarray(c, float), np.asarray(axis, float), 0.06, 0.03, 12)


def test_tracking_associates_by_distance_and_fuses_unoriented_axes():
    tr = ClusterTracker()
    a, b = np.array([1.0, 0.0, 0.6]), np.array([1.0, 0.2, 0.6])
    tr.update([shape(a), shape(b)])
    tr.update([shape(b + 0.005, (0.1, 0, 0.99)), shape(a + 0.004, (0, 0.1, -0.99))])  # order swapped, sign flipped
    tr.update([shape(a - 0.003)])
    assert len(tr.tracks) == 2
    near_a = tr.nearest(a)
    assert len(near_a.shapes) == 3 and np.linalg.norm(near_a.centroid - a) < 0.005
    est = tr.nearest(b).estimate()
    assert abs(est.axis[2]) > 0.99 and est.axis[2] < 0      # signs did not cancel; hanging direction
    tr.update([shape(a + [0.2, 0, 0])])                      # far from both: a new track
    assert len(tr.tracks) == 3
    assert tr.nearest(a, min_frames=4) is None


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
            return [Detection((0, 0, 9, 9), m, 0.9), Detection((20, 0, 29, 9), i, 0.8), Detection((40, 0, 49, 9), m, 0.7)]

    assert mature_in_view(Camera(), Detector()) == 2 and Camera.grabs == 1
    row = dict(truth_cluster=None, outcome="grasped", reason="", mature_total=0, mature_harvested=0, immature_total=0,
               immature_detached=0, gripping_s=10.0, t_start=0.0, t_end=30.0, perception_s=1.0, motion_s=5.0,
               centroid_err_mm=None, axis_err_deg=None)
    failed = {**row, "outcome": "failed", "reason": "no bilateral contact (empty)"}
    robot = summarise([row, failed], 60.0, 60.0, 1, has_truth=False)
    assert robot["clusters_presented"] == 2 and robot["success_rate"] == 0.5
    sim = summarise([row, failed], 60.0, 60.0, 1)   # the simulator matched neither to a cluster: spurious
    assert sim["clusters_presented"] == 0 and sim["spurious_candidates"] == 2
