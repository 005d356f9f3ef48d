"""The harvest state machine (SPEC 5): which phase comes next, given how the last one ended.

Pure: the harvest service does each state's work through the ports and reports its outcome;
the machine answers with the next state and logs the transition with its cause. A fault, an
operator interrupt or an emergency stop leads from every state to SAFE_STOP.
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


# (state, outcome) -> next state. Outcomes are what the service observed.
TABLE: dict[tuple[Phase, str], Phase] = {
    (Phase.GLOBAL_SCAN, "candidates"): Phase.SELECT,
    (Phase.GLOBAL_SCAN, "no candidates"): Phase.NEXT_STOP,
    (Phase.SELECT, "scan poses"): Phase.NEXT_CLUSTER,
    (Phase.SELECT, "none feasible"): Phase.NEXT_STOP,
    (Phase.NEXT_CLUSTER, "next"): Phase.MOVE_TO_SCAN,
    (Phase.NEXT_CLUSTER, "none left"): Phase.NEXT_STOP,
    (Phase.NEXT_CLUSTER, "enough clusters"): Phase.DONE,
    (Phase.MOVE_TO_SCAN, "arrived"): Phase.LOCAL_SCAN,
    (Phase.MOVE_TO_SCAN, "blocked"): Phase.NEXT_CLUSTER,
    (Phase.LOCAL_SCAN, "cluster seen"): Phase.ESTIMATE,
    (Phase.LOCAL_SCAN, "nothing seen"): Phase.WRIST_SEARCH,
    (Phase.WRIST_SEARCH, "cluster seen"): Phase.ESTIMATE,
    (Phase.WRIST_SEARCH, "exhausted"): Phase.NEXT_CLUSTER,
    (Phase.ESTIMATE, "estimated"): Phase.PLAN_GRASP,
    (Phase.ESTIMATE, "no estimate"): Phase.NEXT_CLUSTER,
    (Phase.PLAN_GRASP, "planned"): Phase.APPROACH,
    (Phase.PLAN_GRASP, "rejected"): Phase.NEXT_CLUSTER,
    (Phase.APPROACH, "at harvest pose"): Phase.GRASP,
    (Phase.APPROACH, "blocked"): Phase.RETREAT,
    (Phase.GRASP, "contact"): Phase.HARVEST,
    (Phase.GRASP, "no contact"): Phase.RETREAT,
    (Phase.GRASP, "off centre"): Phase.RECENTRE,
    (Phase.RECENTRE, "re-centred"): Phase.GRASP,
    (Phase.RECENTRE, "blocked"): Phase.RETREAT,
    (Phase.HARVEST, "terminated"): Phase.INSPECT,
    (Phase.INSPECT, "inspected"): Phase.RETREAT,
    (Phase.RETREAT, "at scan pose"): Phase.NEXT_CLUSTER,
    (Phase.NEXT_STOP, "next"): Phase.GLOBAL_SCAN,
    (Phase.NEXT_STOP, "no more stops"): Phase.DONE,
    (Phase.SAFE_STOP, "safe"): Phase.DONE,
}
TO_SAFE_STOP = ("fault", "interrupt", "emergency stop")


@dataclass(frozen=True)
class Step:
    t: float
    source: Phase
    target: Phase
    outcome: str
    cause: str


class HarvestMachine:
    def __init__(self, t: float = 0.0):
        self.state = Phase.GLOBAL_SCAN
        self.steps: list[Step] = []
        self.stop_cause: str | None = None

    @property
    def finished(self) -> bool:
        return self.state == Phase.DONE

    def report(self, t: float, outcome: str, cause: str = "") -> Phase:
        """The outcome of the current state's work; returns the state to do next."""
        if self.finished:
            raise ClaspError(f"the harvest has ended; '{outcome}' came after it")
        if outcome in TO_SAFE_STOP and self.state != Phase.SAFE_STOP:
            target = Phase.SAFE_STOP
            self.stop_cause = f"{outcome}: {cause}" if cause else outcome
        else:
            target = TABLE.get((self.state, outcome))
            if target is None:
                raise ClaspError(f"harvest state '{self.state.value}' has no transition for '{outcome}'")
        self.steps.append(Step(t, self.state, target, outcome, cause))
        self.state = target
        return target
