"""The gripper controller (SPEC 5.4) on scripted current traces."""

import numpy as np
import pytest

from clasp_cli.control.gripper import GripperController, GripperParams, GripperSample, State
from clasp_cli.errors import ConfigError

DT = 0.02
MU = np.array([0.020, 0.024])  # unloaded currents, A


class Plant:
    """Current rises by `k` A per unit of closure past the cluster surface at `contact`, with a
    servo's lag (first order, `tau` s): the closure overshoots contact before the current
    answers, as on the real finger."""

    def __init__(self, contact=(0.3, 0.35), k=0.5, tau=0.06):
        self.contact, self.k, self.tau = np.array(contact), k, tau
        self.i = MU.copy()

    def current(self, alpha):
        static = MU + self.k * np.clip(alpha - self.contact, 0, None)
        self.i += (static - self.i) * (1 - np.exp(-DT / self.tau))
        return self.i.copy()


def run(ctl, plant, seconds, t0=0.0, extra=None):
    t = t0
    for _ in range(int(round(seconds / DT))):
        cur = plant.current(ctl.alpha) if plant else MU
        kwargs = extra(t, ctl) if extra else {}
        cmd = ctl.tick(GripperSample(t, cur, ctl.alpha * 0.046, **kwargs))
        t += DT
    return t, cmd


def calibrated(params: GripperParams | None = None):
    params = params or GripperParams()
    ctl = GripperController(params)
    t, _ = run(ctl, None, params.calibration_s + DT)
    assert ctl.state == State.CLOSE
    return ctl, t


def test_calibration_measures_unloaded_currents():
    ctl, _ = calibrated()
    assert np.allclose(ctl.mu, MU)
    assert np.allclose(ctl.threshold, MU + 0.015)  # I_cal


def test_a_spike_is_not_contact_but_a_sustained_rise_is():
    ctl, t = calibrated()
    for k in range(30):  # fingers far from the cluster; one 100 mA spike on finger 0
        cur = MU + (np.array([0.1, 0.0]) if k == 10 else 0.0)
        ctl.tick(GripperSample(t, cur, np.zeros(2)))
        t += DT
    assert ctl.state == State.CLOSE
    assert ctl.alpha[0] < 0.3 and ctl.alpha[1] == pytest.approx(
        30 * 0.01
    )  # the spike only backed finger 0 off one step
    for _ in range(12):
        ctl.tick(GripperSample(t, MU + 0.03, np.zeros(2)))
        t += DT
    assert ctl.state in (State.CONFIRM, State.HARVEST)


def test_bilateral_confirmation_and_dithering_at_the_threshold():
    ctl, t = calibrated(GripperParams(empty_hold_s=10.0))
    one_sided = Plant(contact=(0.3, 5.0))  # finger 1 never meets anything
    t, _ = run(ctl, one_sided, 3.0, t)
    assert ctl.state == State.CLOSE
    # finger 0 dithers around the closure where its current crosses the threshold
    a0 = np.array(ctl.trace.alpha[-50:])[:, 0]
    assert a0.max() - a0.min() <= 0.03 + 1e-9 and np.all(np.abs(np.diff(a0)) == pytest.approx(0.01))
    crossing = 0.3 + 0.015 / 0.5
    assert abs(a0.mean() - crossing) < 0.02
    ctl2, t2 = calibrated()
    t2, _ = run(ctl2, Plant(), 3.0, t2)
    states = [tr.target for tr in ctl2.transitions]
    assert states[:3] == [State.CLOSE, State.CONFIRM, State.HARVEST]
    confirm = next(tr for tr in ctl2.transitions if tr.target == State.CONFIRM)
    harvest = next(tr for tr in ctl2.transitions if tr.target == State.HARVEST)
    assert harvest.t - confirm.t == pytest.approx(0.3, abs=DT + 1e-9)


def test_baseline_tracks_the_current_from_harvest_onset():
    p = GripperParams()
    ctl, t = calibrated(p)
    plant = Plant()
    for _ in range(500):
        if ctl.state == State.HARVEST:
            break
        t, _ = run(ctl, plant, DT, t)
    assert ctl.state == State.HARVEST
    baseline = ctl.baseline.copy()
    for _ in range(40):
        cur = plant.current(ctl.alpha)
        ctl.tick(GripperSample(t, cur, np.zeros(2)))
        baseline = p.baseline_lambda * baseline + (1 - p.baseline_lambda) * cur
        assert np.allclose(ctl.baseline, baseline)
        assert np.allclose(ctl.threshold, baseline + p.harvest_offset_a)
        t += DT


def test_current_termination_when_the_cluster_stops_resisting():
    p = GripperParams(vision_period_s=100)
    ctl, t = calibrated(p)
    t, _ = run(ctl, Plant(), 2.0, t)
    assert ctl.state == State.HARVEST
    released_at = t
    t, cmd = run(ctl, Plant(contact=(5.0, 5.0)), 2.0, t)  # nothing left between the fingers
    assert ctl.state == State.DONE and ctl.termination == "current"
    done = ctl.transitions[-1].t
    assert done - released_at >= p.release_hold_s - 1e-9
    assert np.all(cmd.finger_position_m == 0) and np.all(cmd.band_velocity_m_s == 0)


class Squeezed(Plant):
    """A cluster held at `level` A above the unloaded current once the fingers reach it: the
    servo's current limit at a grip setpoint."""

    def __init__(self, level):
        super().__init__()
        self.level = level

    def current(self, alpha):
        return MU + np.where(alpha >= self.contact, self.level, 0.0)


@pytest.mark.parametrize("offset_ma, ends", [(20.0, True), (7.0, False)])
def test_release_margin_stays_below_a_small_grip_setpoint(offset_ma, ends):
    """SPEC 6 recommends 7-8 mA for wide clusters, inside SPEC 5.4's 8 mA release margin: held
    at 6.5 mA, a 20 mA grip has let go (the margin as specified), a 7 mA grip still holds."""
    p = GripperParams(vision_period_s=100, current_offset_a=offset_ma / 1000)
    ctl, t = calibrated(p)
    t, _ = run(ctl, Plant(), 2.0, t)
    assert ctl.state == State.HARVEST
    t, _ = run(ctl, Squeezed(0.0065), 2.0, t)
    assert (ctl.state == State.DONE and ctl.termination == "current") == ends
    if not ends:
        run(ctl, Plant(contact=(5.0, 5.0)), 2.0, t)  # it lets go in the end
        assert ctl.state == State.DONE and ctl.termination == "current"


@pytest.mark.parametrize("counts, final", [(0, State.DONE), (3, State.CLOSE)])
def test_vision_termination(counts, final):
    p = GripperParams(vision_period_s=1.0)
    ctl, t = calibrated(p)
    t, _ = run(ctl, Plant(), 3.0, t)  # harvest for a while: the first vision check starts
    assert ctl.state == State.VISION
    assert np.all(ctl.alpha == 0)
    for k in range(p.vision_frames):
        cmd = ctl.tick(GripperSample(t, MU, np.zeros(2), vision_mature_count=counts if k == 3 else 0))
        assert k == p.vision_frames - 1 or cmd.want_vision
        t += DT
    assert ctl.state == final
    if final == State.DONE:
        assert ctl.termination == "vision"


@pytest.mark.parametrize(
    "make_sample, cause",
    [
        (lambda t: GripperSample(t, MU, np.zeros(2), servo_error=True), "servo error"),
        (lambda t: GripperSample(t - 0.5, MU, np.zeros(2)), "stale"),
        (lambda t: GripperSample(t + 0.5, MU, np.zeros(2)), "stale"),
        (lambda t: GripperSample(t, MU + 1.0, np.zeros(2)), "over-current"),
    ],
)
def test_faults_open_the_fingers_and_stop_the_bands(make_sample, cause):
    ctl, t = calibrated()
    t, _ = run(ctl, Plant(), 2.0, t)
    assert ctl.state == State.HARVEST
    cmd = ctl.tick(make_sample(t))
    assert ctl.state == State.FAULT and cause in ctl.transitions[-1].cause
    assert ctl.ended_by == f"fault: {cause}" or ctl.ended_by.startswith(f"fault: {cause} ")
    assert np.all(cmd.finger_position_m == 0) and np.all(cmd.band_velocity_m_s == 0)
    assert ctl.tick(GripperSample(t + DT, MU, np.zeros(2))).band_velocity_m_s.sum() == 0  # stays safe


def test_timeout_is_a_fault():
    ctl, t = calibrated(GripperParams(timeout_s=2.0, vision_period_s=100))
    run(ctl, Plant(), 3.0, t)
    assert ctl.state == State.FAULT and "timeout" in ctl.transitions[-1].cause
    assert ctl.termination == "fault" and ctl.ended_by == "fault: timeout"


def vision_check(ctl, t, count):
    """One vision check that counts `count` mature berries (in one of its frames)."""
    for k in range(ctl.p.vision_frames):
        ctl.tick(GripperSample(t, MU, np.zeros(2), vision_mature_count=count if k == 2 else 0))
        t += DT
    return t


@pytest.mark.parametrize(
    "stall_checks, counts, ended_after",
    [
        (1, (3, 2, 1, 1), 4),  # berries came off until the fourth check saw as many as the third
        (1, (3, 3), 2),
        (2, (3, 3, 2, 2, 2), 5),  # two checks in a row without progress: a fall in between starts again
        (2, (3, 3, 4), 3),  # a higher count is no progress either (an earlier check missed one)
        (0, (3, 3, 3, 3), None),  # off: it closes again each time, as SPEC 5.4 has it
    ],
)
def test_a_harvest_that_takes_nothing_more_off_stops_at_a_vision_check(stall_checks, counts, ended_after):
    """Beyond SPEC 5.4: when no mature berry came off in a whole vision period the bands do not
    reach the ones left; closing again would only run to the timeout (a fault) and roll the
    immature berries longer."""
    ctl, t = calibrated(GripperParams(vision_period_s=1.0, vision_stall_checks=stall_checks, timeout_s=600))
    for n, count in enumerate(counts, 1):
        t, _ = run(ctl, Plant(), 3.0, t)  # close, confirm and harvest until the check starts
        assert ctl.state == State.VISION, n
        t = vision_check(ctl, t, count)
        if n == ended_after:
            assert ctl.state == State.DONE and ctl.termination == ctl.ended_by == "stalled"
            assert np.all(ctl.alpha == 0)
            return
        assert ctl.state == State.CLOSE, n
    assert ended_after is None


def test_parameters_from_a_site_section():
    p = GripperParams.from_mapping(
        {"approach_margin_ma": 20, "harvest_offset_ma": 30, "window_samples": 8, "band_speed_mm_s": 40},
        "site.yaml",
        finger_travel_m=0.04,
    )
    assert p.approach_margin_a == pytest.approx(0.020) and p.harvest_offset_a == pytest.approx(0.030)
    assert p.window_samples == 8 and p.band_speed_m_s == pytest.approx(0.04) and p.finger_travel_m == 0.04
    assert p.release_hold_s == GripperParams().release_hold_s  # a key left out keeps its default
    with pytest.raises(
        ConfigError,
        match=r"site.yaml: gripper_controller: unknown key 'harvest_ofset_ma' "
        r"\(did you mean 'harvest_offset_ma'\?\)",
    ):
        GripperParams.from_mapping({"harvest_ofset_ma": 30}, "site.yaml")
    with pytest.raises(ConfigError, match="baseline_lambda"):
        GripperParams.from_mapping({"baseline_lambda": 1.5})
    with pytest.raises(ConfigError, match="contact can never be detected"):
        GripperParams.from_mapping({"approach_current_offset_ma": 10, "approach_margin_ma": 15})
    with pytest.raises(ConfigError, match=r"'current_offset_ma' = 1e\+06 is outside"):
        GripperParams.from_mapping({"current_offset_ma": 1e6})  # far above what an XC330 can draw
    with pytest.raises(ConfigError, match="'rate_hz' must be a finite number"):
        GripperParams.from_mapping({"rate_hz": "50"})


def test_goal_current_leaves_room_for_contact_then_sets_the_grip():
    p = GripperParams(current_offset_a=0.010, approach_current_offset_a=0.030, vision_period_s=100)
    ctl, t = calibrated(p)
    plant = Plant()
    goals = []
    for _ in range(200):
        cmd = ctl.tick(GripperSample(t, plant.current(ctl.alpha), np.zeros(2)))
        goals.append((t, ctl.state, cmd.finger_current_a.copy(), cmd.band_velocity_m_s.copy()))
        t += DT
    onset = next(t for t, state, _, _ in goals if state == State.HARVEST)
    for t, state, goal, bands in goals:
        expected = 0.010 if state == State.HARVEST else 0.030
        assert np.allclose(goal, MU + expected)
        # only the harvest rolls the bands, once the fingers have relaxed to the grip setpoint
        settled = state == State.HARVEST and t - onset >= p.grip_settle_s - 1e-9
        assert (bands > 0).all() == settled
    assert any(state == State.HARVEST and (bands == 0).all() for _, state, _, bands in goals)


def test_a_finger_closing_fully_on_nothing_ends_the_cycle():
    # finger 1 meets a cluster, finger 0 never does (the cluster is out of its reach)
    ctl, t = calibrated(GripperParams(empty_hold_s=1.0))
    t, cmd = run(ctl, Plant(contact=(2.0, 0.35)), 2.0 + 1.2, t)  # 2 s to close fully (0.01 a tick), 1 s held
    assert ctl.state == State.DONE and ctl.termination == "empty"
    assert "finger 0 closed fully" in ctl.transitions[-1].cause
    assert np.all(cmd.finger_position_m == 0) and np.all(cmd.band_velocity_m_s == 0)
    # not before it has been held: a finger touching at full closure is contact, not emptiness
    ctl, t = calibrated(GripperParams(empty_hold_s=1.0))
    run(ctl, Plant(contact=(2.0, 0.35)), 2.5, t)
    assert ctl.state == State.CLOSE


class AtFullClosure(Plant):
    """`fingers` reach full closure with their current `above` the unloaded one, spiking 7 mA
    higher one tick in five (over the threshold at `above` = 0.012: they dither there)."""

    def __init__(self, above: float, fingers=(0,), **kw):
        super().__init__(**kw)
        self.above, self.fingers, self.ticks = above, fingers, 0

    def current(self, alpha):
        i = super().current(alpha)
        self.ticks += 1
        for f in self.fingers:
            if alpha[f] >= 0.95:
                i[f] = MU[f] + self.above + (0.007 if self.ticks % 5 == 0 else 0.0)
        return i


def test_a_finger_dithering_at_full_closure_on_nothing_ends_the_cycle():
    ctl, t = calibrated(GripperParams(empty_hold_s=1.0))
    run(ctl, AtFullClosure(0.0, contact=(2.0, 0.35)), 2.0 + 1.5, t)
    assert ctl.state == State.DONE and ctl.termination == "empty"  # not a 40 s timeout
    assert "finger 0 closed fully" in ctl.transitions[-1].cause


@pytest.mark.parametrize("other_meets_at, held", [(0.93, True), (0.35, False)])
def test_a_finger_pressing_at_full_closure_holds_what_the_other_finger_holds_in_the_middle(other_meets_at, held):
    """12 mA over its unloaded current: under the 15 mA contact margin, over the 8 mA release
    margin. With the other finger in contact near full closure too, a small cluster is squeezed
    in the middle: held. With the other in contact far out, the cluster was pushed to one side:
    the grip ends empty, for the re-centring."""
    ctl, t = calibrated(GripperParams(empty_hold_s=1.0))
    run(ctl, AtFullClosure(0.012, contact=(2.0, other_meets_at)), 2.0 + 1.5, t)
    if held:
        assert ctl.state == State.HARVEST and ctl.contact.all()
        assert [tr.target for tr in ctl.transitions[-2:]] == [State.CONFIRM, State.HARVEST]
        assert "0" in ctl.transitions[-2].cause and ctl.transitions[-2].cause.endswith("pressing at full closure")
    else:
        assert ctl.state == State.DONE and ctl.termination == "empty"
        assert ctl.contact.tolist() == [False, True]


def test_as_published_a_finger_pressing_at_full_closure_holds_nothing():
    ctl, t = calibrated(GripperParams(empty_hold_s=1.0, hold_at_full_closure=0))
    run(ctl, AtFullClosure(0.012, contact=(2.0, 0.93)), 2.0 + 1.5, t)
    assert ctl.state == State.DONE and ctl.termination == "empty"


@pytest.mark.parametrize("value, says", [(2, "outside"), (0.5, "whole")])
def test_a_bad_full_closure_switch_is_one_line(value, says):
    with pytest.raises(ConfigError, match=f"hold_at_full_closure.*{says}"):
        GripperParams.from_mapping({"hold_at_full_closure": value}, "site.yaml")


def test_both_fingers_pressing_at_full_closure_hold_the_cluster():
    ctl, t = calibrated(GripperParams(empty_hold_s=1.0))
    run(ctl, AtFullClosure(0.012, fingers=(0, 1), contact=(2.0, 2.0)), 2.0 + 1.5, t)
    assert ctl.state == State.HARVEST and ctl.contact.all()
    assert ctl.transitions[-2].cause.endswith("fingers 0 and 1 pressing at full closure")


@pytest.mark.parametrize("value, says", [(-1, "outside"), ("x", "finite number"), (1e9, "outside"), (2.5, "whole")])
def test_a_bad_stall_check_count_is_one_line(value, says):
    with pytest.raises(ConfigError, match=f"vision_stall_checks.*{says}"):
        GripperParams.from_mapping({"vision_stall_checks": value}, "site.yaml")
