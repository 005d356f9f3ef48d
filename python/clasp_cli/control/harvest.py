"""The harvest state machine (SPEC 5): which phase comes next, given how the last one ended.

Pure: the harvest service runs one handler per phase through the ports and reports its
Outcome; the machine answers with the next phase and logs the transition with its cause. A
fault, an operator interrupt or an emergency stop leads from every phase to SAFE_STOP.
`clasp perceive` runs the same machine with PERCEPTION_TABLE: a planned grasp goes on to the
next cluster instead of the approach.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from ..errors import ClaspError


class Phase(str, Enum):
    GLOBAL_SCAN = "global_scan"
    SELECT = "select_candidates"
    MOVE_TO_SCAN = "move_to_scan"
    LOCAL_SCAN = "local_scan"
    WRIST_SEARCH = "wrist_search"
    ESTIMATE = "estimate_cluster"
    PLAN_GRASP = "plan_grasp"
    APPROACH = "approach"
    GRASP = "grasp"
    RECENTRE = "recentre"
    HARVEST = "harvest"
    INSPECT = "inspect"
    RETREAT = "retreat"
    NEXT_CLUSTER = "next_cluster"
    STOW = "stow"
    NEXT_STOP = "next_stop"
    DONE = "done"
    SAFE_STOP = "safe_stop"


class Outcome(str, Enum):
    """How a phase's work ended: what the service observed. The values are the records' words."""

    CANDIDATES = "candidates"
    NO_CANDIDATES = "no candidates"
    SCAN_POSES = "scan poses"
    NONE_FEASIBLE = "none feasible"
    NEXT = "next"
    NONE_LEFT = "none left"
    ENOUGH = "enough clusters"
    NO_MORE_STOPS = "no more stops"
    ARRIVED = "arrived"
    BLOCKED = "blocked"
    SEEN = "cluster seen"
    NOTHING_SEEN = "nothing seen"
    EXHAUSTED = "exhausted"
    ESTIMATED = "estimated"
    PLANNED = "planned"
    REJECTED = "rejected"
    AT_HARVEST_POSE = "at harvest pose"
    CONTACT = "contact"
    NO_CONTACT = "no contact"
    OFF_CENTRE = "off centre"
    RECENTRED = "re-centred"
    TERMINATED = "terminated"
    INSPECTED = "inspected"
    SERVO_FAULT = "servo fault"  # a gripper servo shut down while a grip was held or let go, and was rebooted
    AT_SCAN_POSE = "at scan pose"
    STOWED = "stowed"
    SAFE = "safe"
    FAULT = "fault"
    INTERRUPT = "interrupt"
    EMERGENCY_STOP = "emergency stop"


Ph, Out = Phase, Outcome
# (phase, outcome) -> next phase.
TABLE: dict[tuple[Phase, Outcome], Phase] = {
    (Ph.GLOBAL_SCAN, Out.CANDIDATES): Ph.SELECT,
    (Ph.GLOBAL_SCAN, Out.NO_CANDIDATES): Ph.NEXT_STOP,
    (Ph.SELECT, Out.SCAN_POSES): Ph.NEXT_CLUSTER,
    (Ph.SELECT, Out.NONE_FEASIBLE): Ph.NEXT_STOP,
    (Ph.NEXT_CLUSTER, Out.NEXT): Ph.MOVE_TO_SCAN,
    # the arm stowed before the platform moves on, or the session ends
    (Ph.NEXT_CLUSTER, Out.NONE_LEFT): Ph.STOW,
    (Ph.NEXT_CLUSTER, Out.ENOUGH): Ph.STOW,
    (Ph.STOW, Out.STOWED): Ph.NEXT_STOP,
    (Ph.MOVE_TO_SCAN, Out.ARRIVED): Ph.LOCAL_SCAN,
    (Ph.MOVE_TO_SCAN, Out.BLOCKED): Ph.NEXT_CLUSTER,
    (Ph.LOCAL_SCAN, Out.SEEN): Ph.ESTIMATE,
    (Ph.LOCAL_SCAN, Out.NOTHING_SEEN): Ph.WRIST_SEARCH,
    (Ph.WRIST_SEARCH, Out.SEEN): Ph.ESTIMATE,
    (Ph.WRIST_SEARCH, Out.EXHAUSTED): Ph.NEXT_CLUSTER,
    (Ph.ESTIMATE, Out.ESTIMATED): Ph.PLAN_GRASP,
    (Ph.PLAN_GRASP, Out.PLANNED): Ph.APPROACH,
    (Ph.PLAN_GRASP, Out.REJECTED): Ph.NEXT_CLUSTER,
    (Ph.APPROACH, Out.AT_HARVEST_POSE): Ph.GRASP,
    (Ph.APPROACH, Out.BLOCKED): Ph.RETREAT,
    (Ph.GRASP, Out.CONTACT): Ph.HARVEST,
    (Ph.GRASP, Out.NO_CONTACT): Ph.RETREAT,
    (Ph.GRASP, Out.OFF_CENTRE): Ph.RECENTRE,
    (Ph.GRASP, Out.SERVO_FAULT): Ph.RETREAT,
    (Ph.RECENTRE, Out.RECENTRED): Ph.GRASP,
    (Ph.RECENTRE, Out.BLOCKED): Ph.RETREAT,
    (Ph.RECENTRE, Out.SERVO_FAULT): Ph.RETREAT,
    (Ph.HARVEST, Out.TERMINATED): Ph.INSPECT,
    (Ph.HARVEST, Out.SERVO_FAULT): Ph.RETREAT,
    (Ph.INSPECT, Out.INSPECTED): Ph.RETREAT,
    (Ph.INSPECT, Out.SERVO_FAULT): Ph.RETREAT,
    (Ph.RETREAT, Out.SERVO_FAULT): Ph.RETREAT,
    (Ph.RETREAT, Out.AT_SCAN_POSE): Ph.NEXT_CLUSTER,
    (Ph.NEXT_STOP, Out.NEXT): Ph.GLOBAL_SCAN,
    (Ph.NEXT_STOP, Out.NO_MORE_STOPS): Ph.DONE,
    (Ph.SAFE_STOP, Out.SAFE): Ph.DONE,
}
# Perception alone (`clasp perceive`): each cluster ends with its grasp plan.
PERCEPTION_TABLE = {**TABLE, (Ph.PLAN_GRASP, Out.PLANNED): Ph.NEXT_CLUSTER}
TO_SAFE_STOP = (Out.FAULT, Out.INTERRUPT, Out.EMERGENCY_STOP)


@dataclass(frozen=True)
class Step:
    t: float
    source: Phase
    target: Phase
    outcome: Outcome
    cause: str


class HarvestMachine:
    def __init__(self, table: dict[tuple[Phase, Outcome], Phase] = TABLE):
        self.table = table
        self.state = Phase.GLOBAL_SCAN
        self.steps: list[Step] = []
        self.stop_cause: str | None = None

    @property
    def finished(self) -> bool:
        return self.state == Phase.DONE

    def report(self, t: float, outcome: Outcome, cause: str = "") -> Phase:
        """The outcome of the current phase's work; returns the phase to do next."""
        try:
            outcome = Outcome(outcome)  # a record's word read back is an outcome too
        except ValueError:
            raise ClaspError(f"'{outcome}' is not an outcome of a harvest phase") from None
        if self.finished:
            raise ClaspError(f"the harvest has ended; '{outcome.value}' came after it")
        if outcome in TO_SAFE_STOP and self.state != Phase.SAFE_STOP:
            target = Phase.SAFE_STOP
            self.stop_cause = f"{outcome.value}: {cause}" if cause else outcome.value
        else:
            target = self.table.get((self.state, outcome))
            if target is None:
                raise ClaspError(f"harvest state '{self.state.value}' has no transition for '{outcome.value}'")
        self.steps.append(Step(t, self.state, target, outcome, cause))
        self.state = target
        return target
