"""The harvest app services: the autonomous harvest as one handler per phase (flow) with its
listeners (truth scoring, records, live display), perception alone (perceive), and the
gripper on its own (gripper tests, the selectivity survey)."""
