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
    NO_ESTIMATE = "no estimate"
    PLANNED = "planned"
    REJECTED = "rejected"
    AT_HARVEST_POSE = "at harvest pose"
    CONTACT = "contact"
    NO_CONTACT = "no contact"
    OFF_CENTRE = "off centre"
    RECENTRED = "re-centred"
    TERMINATED = "terminated"
    INSPECTED = "inspected"
    AT_SCAN_POSE = "at scan pose"
    SAFE = "safe"
    FAULT = "fault"
    INTERRUPT = "interrupt"
    EMERGENCY_STOP = "emergency stop"


P, O = Phase, Outcome
# (phase, outcome) -> next phase.
TABLE: dict[tuple[Phase, Outcome], Phase] = {
    (P.GLOBAL_SCAN, O.CANDIDATES): P.SELECT,
    (P.GLOBAL_SCAN, O.NO_CANDIDATES): P.NEXT_STOP,
    (P.SELECT, O.SCAN_POSES): P.NEXT_CLUSTER,
    (P.SELECT, O.NONE_FEASIBLE): P.NEXT_STOP,
    (P.NEXT_CLUSTER, O.NEXT): P.MOVE_TO_SCAN,
    (P.NEXT_CLUSTER, O.NONE_LEFT): P.NEXT_STOP,
    (P.NEXT_CLUSTER, O.ENOUGH): P.DONE,
    (P.MOVE_TO_SCAN, O.ARRIVED): P.LOCAL_SCAN,
    (P.MOVE_TO_SCAN, O.BLOCKED): P.NEXT_CLUSTER,
    (P.LOCAL_SCAN, O.SEEN): P.ESTIMATE,
    (P.LOCAL_SCAN, O.NOTHING_SEEN): P.WRIST_SEARCH,
    (P.WRIST_SEARCH, O.SEEN): P.ESTIMATE,
    (P.WRIST_SEARCH, O.EXHAUSTED): P.NEXT_CLUSTER,
    (P.ESTIMATE, O.ESTIMATED): P.PLAN_GRASP,
    (P.ESTIMATE, O.NO_ESTIMATE): P.NEXT_CLUSTER,
    (P.PLAN_GRASP, O.PLANNED): P.APPROACH,
    (P.PLAN_GRASP, O.REJECTED): P.NEXT_CLUSTER,
    (P.APPROACH, O.AT_HARVEST_POSE): P.GRASP,
    (P.APPROACH, O.BLOCKED): P.RETREAT,
    (P.GRASP, O.CONTACT): P.HARVEST,
    (P.GRASP, O.NO_CONTACT): P.RETREAT,
    (P.GRASP, O.OFF_CENTRE): P.RECENTRE,
    (P.RECENTRE, O.RECENTRED): P.GRASP,
    (P.RECENTRE, O.BLOCKED): P.RETREAT,
    (P.HARVEST, O.TERMINATED): P.INSPECT,
    (P.INSPECT, O.INSPECTED): P.RETREAT,
    (P.RETREAT, O.AT_SCAN_POSE): P.NEXT_CLUSTER,
    (P.NEXT_STOP, O.NEXT): P.GLOBAL_SCAN,
    (P.NEXT_STOP, O.NO_MORE_STOPS): P.DONE,
    (P.SAFE_STOP, O.SAFE): P.DONE,
}
# Perception alone (`clasp perceive`): each cluster ends with its grasp plan.
PERCEPTION_TABLE = {**TABLE, (P.PLAN_GRASP, O.PLANNED): P.NEXT_CLUSTER}
TO_SAFE_STOP = (O.FAULT, O.INTERRUPT, O.EMERGENCY_STOP)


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
            outcome = Outcome(outcome)   # a record's word read back is an outcome too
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
