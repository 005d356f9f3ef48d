"""The fault matrix (sim/faults.py), row by row: a harvest on the emulated devices (the real
drivers, the Dynamixel emulator, the stepper firmware in simavr) with one fault injected
through `clasp harvest --inject`. Every row must end safely — the emulators, not the host,
say the devices came to rest — with one clear line where the session stopped, the records
of what came before intact, and the session going on where the row says it recovers."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from clasp_cli.sim.faults import FAULTS

ROOT = Path(__file__).resolve().parents[1]

EXIT = {"sigint": 128 + signal.SIGINT, "sigterm": 128 + signal.SIGTERM}
# Where a row needs its own moment: the overload is armed early and fires at the first contact.
AT_S = {"dxl-overload": 4.0, "dxl-overload-release": 4.0}
# What the one line (or the records) must name, row by row: the cause, not just "an error".
CAUSE = {
    "dxl-burst": "status packet",
    "dxl-cable": "no status packet",
    "host-hang": "watchdog",
    "stepper-stall": "STALL 0",
    "encoder-slip": "STALL 1",
    "limit-switch": "LIMIT",
    "stepper-unplugged": "port",
    "camera-stops": "Frame didn't arrive",
    "disk-full": "disk is full",
    "sigint": "Ctrl-C",
    "sigterm": "SIGTERM",
}


def run_cli(*args):
    """In its own process: the signal rows signal the process they run in."""
    return subprocess.run(
        [sys.executable, "-c", "from clasp_cli.cli.main import main; main()", *args],
        env={**os.environ, "CLASP_ROOT": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=300,
    )


def _session(tmp_path, name):
    out = tmp_path / name
    at = AT_S.get(name)
    r = run_cli(
        *("harvest", "--backend", "emulated", "--stops", "1", "--clusters", "1", "--detector", "oracle"),
        *("--inject", name if at is None else f"{name}@{at}", "--out", str(out), "--json"),
    )
    db = sqlite3.connect(f"file:{out / 'session.db'}?mode=ro", uri=True)
    transitions = db.execute("SELECT source, target, outcome, cause FROM transitions").fetchall()
    clusters = db.execute("SELECT outcome, reason FROM clusters").fetchall()
    return r, json.loads(r.stdout), transitions, clusters


@pytest.mark.parametrize("name", list(FAULTS))
def test_every_fault_in_the_matrix_ends_safely(tmp_path, name):
    fault = FAULTS[name]
    r, report, transitions, clusters = _session(tmp_path, name)
    # a session that ended before the fault's moment says why: its interruption and last lines
    why = (report["fault"], report["interrupted"], r.stderr[-1500:])
    assert report["fault"]["name"] == name and report["fault"]["fired_s"] is not None, why
    assert report["fault"]["injection_error"] is None
    assert report["stopped_safely"], report["final_state"]
    assert "Traceback" not in r.stderr
    assert transitions and transitions[0][0] == "global_scan"  # what came before the fault is recorded
    if fault.ends == "recovered":
        assert r.returncode == 0, r.stderr[-2000:]
        assert report["interrupted"] is None and transitions[-1][1] == "done"
        assert not any(t[1] == "safe_stop" for t in transitions)
        return
    assert r.returncode == EXIT.get(name, 2), r.stderr[-2000:]
    # case apart: a hung host trips whichever watchdog runs out first, the servos' ("bus
    # watchdog") or the stepper firmware's ("WATCHDOG"), and either names the cause
    cause = CAUSE[name].lower()
    assert report["interrupted"] and cause in report["interrupted"].lower(), report["interrupted"]
    if name not in EXIT:
        error_lines = [line for line in r.stderr.splitlines() if line.startswith("error:")]
        assert len(error_lines) == 1 and cause in error_lines[0].lower(), r.stderr[-2000:]
    if name != "disk-full":  # a full disk takes no more records: the safe stop is on the line and in summary.json
        assert [t[1] for t in transitions[-2:]] == ["safe_stop", "done"], transitions[-3:]


def test_line_faults_were_really_on_the_line(tmp_path):
    """A recovered row passes only if its fault happened: the emulator counts what it did."""
    for name, kind in (("dxl-crc", "crc"), ("dxl-drop", "drop")):
        _, report, _, _ = _session(tmp_path, name)
        assert report["fault"]["line_faults_applied"][kind] == 1


def test_an_overload_mid_grip_is_recovered_and_the_cluster_fails(tmp_path):
    r, report, transitions, clusters = _session(tmp_path, "dxl-overload")
    assert any(t[2] == "servo fault" and "rebooted" in t[3] for t in transitions), transitions
    assert ("failed", "gripper servo fault (finger_left: overload)") in clusters
    servos = report["final_state"]["servos"]
    assert servos["finger_left"]["hardware_error"] == 0  # rebooted, not power-cycled


def test_a_shutdown_first_heard_as_the_grip_is_let_go_is_recovered_as_mid_grip(tmp_path):
    """The host may hear of a finger's shutdown only at its next word with that servo, the
    release that opens the fingers after the grip: the grip's fault still, not the session's."""
    r, report, transitions, clusters = _session(tmp_path, "dxl-overload-release")
    faults = [t for t in transitions if t[2] == "servo fault"]
    assert faults and faults[0][0] in ("recentre", "inspect", "retreat"), transitions
    assert r.returncode == 0 and transitions[-1][1] == "done", r.stderr[-2000:]
    assert ("failed", "gripper servo fault (finger_left: overload)") in clusters
    assert report["final_state"]["servos"]["finger_left"]["hardware_error"] == 0


def test_the_readme_table_is_the_matrix():
    text = (ROOT / "README.md").read_text()
    table = text[text.index("### The fault matrix") : text.index("### Defects and bad input")]
    for name in FAULTS:
        assert f"`{name}`" in table, name
    assert f"**{len(FAULTS)} faults in the matrix, {len(FAULTS)} handled safely**" in table
