"""The gripper's current-feedback controller (SPEC 5.4), one 50 Hz tick at a time.

Each finger servo runs in current-based position control: its goal position follows a
normalised closure alpha_i, its goal current bounds the force it can apply. Only the rolling
bands pull berries, and they roll only while harvesting; so the goal current leaves room for
contact detection while closing (mu_i + approach_current_offset) and becomes the grip
setpoint at harvest onset (mu_i + current_offset, chosen from the cluster size: SPEC 6).
The present current rises when a cluster resists closure and stands in for force:

  CALIBRATE  hold open, measure each finger's unloaded current mu_i
  CLOSE      alpha_i += Delta while I_i <= I_th,i, -= Delta above it (no dead band: the finger
             dithers at the threshold), I_th,i = mu_i + I_cal; contact when the window average
             exceeds I_th,i (a spike is not contact). Contact is latched: while the finger
             dithers, its average sits at the threshold, so it stays in contact until the
             average falls back within release_margin of mu_i (nothing resists any more).
             Beyond SPEC 5.4: a finger at full closure still pressing above release_margin
             holds the cluster where the other finger, near full closure too, holds or
             presses it (the bands give around a small cluster, whose squeeze can stay under
             I_cal all the way in).
  CONFIRM    both fingers in contact, held contact_confirm_s
  HARVEST    bands roll; I_bar_i <- lambda I_bar_i + (1 - lambda) I_i from the onset, and
             I_th,i = I_bar_i + delta. The bands start grip_settle_s after each entry: the
             fingers still squeeze at the approach current (3 N) while they relax to the
             setpoint, and bands rolling then pull immature berries off (in the simulator,
             pulls of up to 2.7 N for 10-20 ms at every onset, against the setpoint's 1.25 N)
  VISION     every vision_period_s: open, count mature berries over vision_frames frames
  DONE       by current (both window averages within release_margin of mu_i for
             release_hold_s: the cluster no longer resists; the margin is at most half the
             grip setpoint, see release_margin_a), by vision (the largest count
             below the threshold), or because a finger closed fully without contact for
             empty_hold_s (nothing, or nothing left, between the fingers: "empty"/"emptied")
  FAULT      servo error, stale samples, over-current or timeout: open, stop the bands
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np

from ..config import fail, number, unknown_keys


class State(str, Enum):
    CALIBRATE = "calibrate"
    CLOSE = "close"
    CONFIRM = "confirm"
    HARVEST = "harvest"
    VISION = "vision"
    DONE = "done"
    FAULT = "fault"


FULLY_CLOSED_STEPS = 3  # closure steps short of 1 that still count as fully closed (see _close)
# How far short of full closure (a share of the travel: 4.6 mm) the other finger may stand for
# a cluster pressed at full closure to count as held in the middle (see _close).
SQUEEZED_IN_MIDDLE = 0.1
INT_FIELDS = frozenset(
    {"window_samples", "vision_frames", "vision_mature_threshold", "vision_stall_checks", "hold_at_full_closure"}
)
# Physical bounds of the site keys that have one: an XC330 stalls at about 1.8 A; a controller
# ticking faster than the bus's 1 Mbps round trip, or waiting for hours, is a typo.
SITE_KEY_MAX = {
    "closure_step": 1.0,
    "rate_hz": 200.0,
    "window_samples": 500,
    "vision_frames": 100,
    "vision_mature_threshold": 1000,
    "vision_stall_checks": 100,
    "hold_at_full_closure": 1,
    "approach_margin_ma": 1800,
    "harvest_offset_ma": 1800,
    "release_margin_ma": 1800,
    "current_offset_ma": 1800,
    "approach_current_offset_ma": 1800,
    "overcurrent_ma": 1800,
    "band_speed_mm_s": 500,
    "timeout_s": 3600,
    "vision_period_s": 3600,
}


@dataclass(frozen=True)
class GripperParams:
    """SPEC 5.4's table as defaults; currents in A, times in s (site files use mA and mm)."""

    closure_step: float = 0.01  # Delta, per tick
    approach_margin_a: float = 0.015  # I_cal
    baseline_lambda: float = 0.97  # lambda (about 0.67 s at 50 Hz)
    harvest_offset_a: float = 0.035  # delta
    rate_hz: float = 50.0
    window_samples: int = 12  # 240 ms
    contact_confirm_s: float = 0.3
    release_margin_a: float = 0.008
    release_hold_s: float = 0.8
    vision_period_s: float = 5.0
    vision_frames: int = 8
    vision_mature_threshold: int = 1  # stop when the largest count falls below this
    # Beyond SPEC 5.4: stop when this many vision checks in a row saw no fewer mature berries than
    # the check before (none came off in a whole vision period: the bands do not reach the ones
    # left), instead of closing again until the timeout; 0 never stops so.
    vision_stall_checks: int = 1
    # Beyond SPEC 5.4: 1, a finger at full closure still pressing above the release margin holds
    # the cluster where the other finger, near full closure too, holds or presses it (see
    # _close); 0, as published.
    hold_at_full_closure: int = 1
    calibration_s: float = 0.5
    current_offset_a: float = 0.010  # harvest goal current above mu_i: the grip (from `clasp force sweep`)
    approach_current_offset_a: float = (
        0.030  # goal current above mu_i while closing: above I_cal, or no contact is seen
    )
    overcurrent_a: float = 0.400
    stale_s: float = 0.1  # a sample older than this (or not newer) is stale
    timeout_s: float = 40.0
    empty_hold_s: float = 1.0  # a finger fully closed without contact this long: nothing to grip
    grip_settle_s: float = 0.1  # bands wait this long at the grip setpoint (see HARVEST)
    band_speed_m_s: float = 0.06
    finger_travel_m: float = 0.046  # travel from open (alpha 0) to closed (alpha 1)

    # site-file key -> (field, factor to SI)
    SITE_KEYS = {
        "closure_step": ("closure_step", 1.0),
        "approach_margin_ma": ("approach_margin_a", 1e-3),
        "baseline_lambda": ("baseline_lambda", 1.0),
        "harvest_offset_ma": ("harvest_offset_a", 1e-3),
        "rate_hz": ("rate_hz", 1.0),
        "window_samples": ("window_samples", 1),
        "contact_confirm_s": ("contact_confirm_s", 1.0),
        "release_margin_ma": ("release_margin_a", 1e-3),
        "release_hold_s": ("release_hold_s", 1.0),
        "vision_period_s": ("vision_period_s", 1.0),
        "vision_frames": ("vision_frames", 1),
        "vision_mature_threshold": ("vision_mature_threshold", 1),
        "vision_stall_checks": ("vision_stall_checks", 1),
        "hold_at_full_closure": ("hold_at_full_closure", 1),
        "calibration_s": ("calibration_s", 1.0),
        "current_offset_ma": ("current_offset_a", 1e-3),
        "overcurrent_ma": ("overcurrent_a", 1e-3),
        "approach_current_offset_ma": ("approach_current_offset_a", 1e-3),
        "stale_s": ("stale_s", 1.0),
        "timeout_s": ("timeout_s", 1.0),
        "empty_hold_s": ("empty_hold_s", 1.0),
        "grip_settle_s": ("grip_settle_s", 1.0),
        "band_speed_mm_s": ("band_speed_m_s", 1e-3),
    }

    @classmethod
    def from_mapping(
        cls, values: dict, path: Path | str = "site file", where: str = "gripper_controller", **fields
    ) -> "GripperParams":
        """From a site file's gripper_controller section (units in the key names); keys it
        leaves out keep the defaults above, `fields` set others (in SI). Every problem is one
        ConfigError naming the file, the key and, for a typo, the nearest valid key."""
        unknown_keys(path, where, values, cls.SITE_KEYS)
        kwargs = dict(fields)
        for key in values:
            name, factor = cls.SITE_KEYS[key]
            value = number(path, where, values, key, low=0, high=SITE_KEY_MAX.get(key))
            if name in INT_FIELDS and value != int(value):
                raise fail(path, where, f"{key!r} = {value:g} must be a whole number")
            kwargs[name] = int(value) if name in INT_FIELDS else value * factor
        p = cls(**kwargs)
        if not (0 < p.baseline_lambda < 1) or p.window_samples < 1 or p.rate_hz <= 0:
            raise fail(path, where, "needs 0 < baseline_lambda < 1, window_samples >= 1 and rate_hz > 0")
        if p.approach_current_offset_a <= p.approach_margin_a:
            # the goal current bounds the present current: below mu + I_cal no contact is ever seen
            raise fail(
                path,
                where,
                f"approach_current_offset_ma ({p.approach_current_offset_a * 1e3:g}) must exceed "
                f"approach_margin_ma ({p.approach_margin_a * 1e3:g}), or contact can never be detected",
            )
        return p


@dataclass(frozen=True)
class GripperSample:
    t: float  # s
    current_a: np.ndarray  # (2,) present current of the finger servos
    position_m: np.ndarray  # (2,) finger travel from open
    servo_error: bool = False
    vision_mature_count: int | None = None  # one frame's count, when a frame was taken this tick


@dataclass(frozen=True)
class GripperCommand:
    finger_position_m: np.ndarray  # (2,) goal positions
    finger_current_a: np.ndarray  # (2,) goal currents (force bound)
    band_velocity_m_s: np.ndarray  # (2,)
    want_vision: bool = False  # the fingers are open for a vision count: send counts


@dataclass
class Transition:
    t: float
    source: State
    target: State
    cause: str


@dataclass
class Trace:
    """What each tick saw and decided, for logs and plots."""

    t: list = field(default_factory=list)
    current: list = field(default_factory=list)
    threshold: list = field(default_factory=list)
    alpha: list = field(default_factory=list)
    state: list = field(default_factory=list)


class GripperController:
    def __init__(self, params: GripperParams):
        self.p = params
        self.state = State.CALIBRATE
        self.alpha = np.zeros(2)
        self.mu = np.zeros(2)
        self.baseline = np.zeros(2)
        self.threshold = np.full(2, np.inf)
        self.window: deque = deque(maxlen=params.window_samples)
        self.transitions: list[Transition] = []
        self.trace = Trace()
        self.termination: str | None = None
        self._t0 = None
        self._last_t = None
        self._entered = 0.0
        self._calibration: list[np.ndarray] = []
        self._since: float | None = None  # start of a condition being held (confirm, release)
        self._harvest_onset: float | None = None
        self._grip_from = 0.0  # when the grip setpoint last took over (HARVEST entered)
        self._last_vision: float = 0.0
        self._counts: list[int] = []
        self._last_count: int | None = None  # the last vision check's count
        self._stalled = 0  # vision checks in a row that saw no fewer than the one before
        self.contact = np.zeros(2, bool)

    # -- helpers ----------------------------------------------------------------------------
    def _go(self, t: float, target: State, cause: str) -> None:
        self.transitions.append(Transition(t, self.state, target, cause))
        self.state = target
        self._entered = t
        self._since = None

    def _command(self, bands: bool = False, want_vision: bool = False) -> GripperCommand:
        offset = self.p.current_offset_a if self.state == State.HARVEST else self.p.approach_current_offset_a
        return GripperCommand(
            self.alpha * self.p.finger_travel_m,
            self.mu + offset,
            np.full(2, self.p.band_speed_m_s if bands else 0.0),
            want_vision,
        )

    def _regulate(self, current: np.ndarray) -> None:
        """+-Delta per tick against the threshold, no dead band."""
        self.alpha = np.clip(
            self.alpha + np.where(current > self.threshold, -self.p.closure_step, self.p.closure_step), 0.0, 1.0
        )

    def _update_contact(self, avg: np.ndarray) -> np.ndarray:
        self.contact = np.where(
            avg > self.mu + self.p.approach_margin_a,
            True,
            np.where(avg <= self.mu + self.p.release_margin_a, False, self.contact),
        )
        return self.contact

    def _held(self, condition: bool, t: float, duration: float) -> bool:
        if not condition:
            self._since = None
            return False
        if self._since is None:
            self._since = t
        return t - self._since >= duration - 1e-9

    @property
    def ended_by(self) -> str | None:
        """What ended the grip, as records and tables keep it: the termination, and for a fault
        which one ("fault: timeout", over-current, stale samples, servo error)."""
        if self.termination != "fault":
            return self.termination
        return f"fault: {self.transitions[-1].cause.split(' (')[0]}"

    def _fault(self, s: GripperSample) -> str | None:
        if s.servo_error:
            return "servo error"
        if self._last_t is not None and (s.t <= self._last_t or s.t - self._last_t > self.p.stale_s):
            return f"stale samples ({s.t - self._last_t:+.3f} s since the last)"
        if np.any(np.abs(s.current_a) > self.p.overcurrent_a):  # signed: either way
            return f"over-current ({np.max(np.abs(s.current_a)) * 1000:.0f} mA)"
        if s.t - self._t0 > self.p.timeout_s:
            return f"timeout ({self.p.timeout_s:g} s)"
        return None

    # -- the tick ---------------------------------------------------------------------------
    def tick(self, s: GripperSample) -> GripperCommand:
        current = np.asarray(s.current_a, float)
        if self._t0 is None:
            self._t0 = s.t
        if self.state in (State.DONE, State.FAULT):
            self._record(s.t, current)
            return GripperCommand(np.zeros(2), self.mu + self.p.current_offset_a, np.zeros(2))
        cause = self._fault(s)
        self._last_t = s.t
        if cause:
            self.alpha[:] = 0.0
            self.termination = "fault"
            self._go(s.t, State.FAULT, cause)
            self._record(s.t, current)
            return GripperCommand(np.zeros(2), self.mu + self.p.current_offset_a, np.zeros(2))
        self.window.append(current)
        avg = np.mean(self.window, axis=0)
        cmd = getattr(self, f"_{self.state.value}")(s.t, current, avg, s)
        self._record(s.t, current)
        return cmd

    def _record(self, t, current) -> None:
        tr = self.trace
        tr.t.append(t)
        tr.current.append(current.copy())
        tr.threshold.append(self.threshold.copy())
        tr.alpha.append(self.alpha.copy())
        tr.state.append(self.state.value)

    def _calibrate(self, t, current, avg, s) -> GripperCommand:
        self._calibration.append(current)
        if t - self._entered >= self.p.calibration_s - 1e-9 and len(self._calibration) >= self.p.window_samples:
            self.mu = np.mean(self._calibration, axis=0)
            self.threshold = self.mu + self.p.approach_margin_a
            self.window.clear()
            self._go(t, State.CLOSE, f"unloaded currents {self.mu[0] * 1e3:.1f}, {self.mu[1] * 1e3:.1f} mA")
        return self._command()

    def _close(self, t, current, avg, s) -> GripperCommand:
        self._regulate(current)
        contact = self._update_contact(avg)
        # A finger at full closure steps back a closure step or two on every noise spike above
        # its threshold while its window average stays below: it counts as fully closed.
        full = self.alpha >= 1.0 - FULLY_CLOSED_STEPS * self.p.closure_step
        # Fully closed and still pressing, above the release margin: the bands give around a
        # small cluster, and the squeeze of a few berries stays under the contact margin all the
        # way in. Where the other finger holds or presses too, near full closure itself, the
        # cluster is between them in the middle (farther out, it was pushed to one side: the
        # re-centring's case).
        held = contact | (full & (avg > self.mu + self.p.release_margin_a))
        middle = self.alpha.min() >= 1.0 - SQUEEZED_IN_MIDDLE
        pressing = ""
        if self.p.hold_at_full_closure and middle and held.all() and not contact.all():
            fingers = " and ".join(str(i) for i in np.flatnonzero(held & ~contact))
            pressing = f", {'fingers' if ' and ' in fingers else 'finger'} {fingers} pressing at full closure"
            self.contact = contact = held
        # A finger went all the way without meeting anything: nothing (left) between them.
        closed = full & ~contact
        if contact.all():
            self._go(t, State.CONFIRM, "both fingers in contact" + pressing)
        elif self._held(bool(np.any(closed)), t, self.p.empty_hold_s):
            finger = int(np.argmax(closed))
            self.alpha[:] = 0.0
            self.termination = "empty" if self._harvest_onset is None else "emptied"
            self._go(t, State.DONE, f"finger {finger} closed fully without contact for {self.p.empty_hold_s:g} s")
        return self._command()

    def _confirm(self, t, current, avg, s) -> GripperCommand:
        self._regulate(current)
        contact = self._update_contact(avg)
        if not contact.all():
            self._go(t, State.CLOSE, f"finger {int(np.argmin(contact))} lost contact before confirmation")
        elif self._held(True, t, self.p.contact_confirm_s):
            self.baseline = avg.copy()
            self.threshold = self.baseline + self.p.harvest_offset_a
            if self._harvest_onset is None:
                self._harvest_onset = t
            self._grip_from = self._last_vision = t
            self._go(t, State.HARVEST, f"bilateral contact held {self.p.contact_confirm_s:g} s")
            self._since = None
        return self._command()

    @property
    def release_margin_a(self) -> float:
        """The harvest's release test: SPEC 5.4's margin, or half the grip setpoint where that is
        smaller. SPEC 6's selective setpoints for wide clusters (7-8 mA) lie inside the 8 mA
        margin, so a cluster still gripped would read as released at once; half the setpoint
        still stands well clear of the current noise."""
        return min(self.p.release_margin_a, self.p.current_offset_a / 2)

    def _harvest(self, t, current, avg, s) -> GripperCommand:
        p = self.p
        self.baseline = p.baseline_lambda * self.baseline + (1 - p.baseline_lambda) * current
        self.threshold = self.baseline + p.harvest_offset_a
        self._regulate(current)
        released = bool(np.all(avg <= self.mu + self.release_margin_a))
        if self._held(released, t, p.release_hold_s):
            self.termination = "current"
            self.alpha[:] = 0.0
            self._go(
                t,
                State.DONE,
                f"both currents within {self.release_margin_a * 1e3:g} mA of unloaded for {p.release_hold_s:g} s",
            )
            return self._command()
        if t - self._last_vision >= p.vision_period_s - 1e-9:
            self.alpha[:] = 0.0
            self._counts = []
            self._go(t, State.VISION, f"vision check every {p.vision_period_s:g} s")
            return self._command(want_vision=True)
        return self._command(bands=t - self._grip_from >= p.grip_settle_s - 1e-9)

    def _vision(self, t, current, avg, s) -> GripperCommand:
        p = self.p
        if s.vision_mature_count is not None:
            self._counts.append(int(s.vision_mature_count))
        if len(self._counts) >= p.vision_frames:
            best = max(self._counts)
            self._last_vision = t
            if best < p.vision_mature_threshold:
                self.termination = "vision"
                self._go(t, State.DONE, f"at most {best} mature berries in {p.vision_frames} frames")
                return self._command()
            self._stalled = self._stalled + 1 if self._last_count is not None and best >= self._last_count else 0
            self._last_count = best
            if p.vision_stall_checks and self._stalled >= p.vision_stall_checks:
                self.termination = "stalled"
                self._go(
                    t,
                    State.DONE,
                    f"{best} mature berries still seen, none off since the last check: the bands miss them",
                )
                return self._command()
            self.threshold = self.mu + p.approach_margin_a
            self.window.clear()
            self.contact[:] = False
            self._go(t, State.CLOSE, f"{best} mature berries still seen: close again")
        return self._command(want_vision=self.state == State.VISION)
