"""clasp eval: the interval maths against known values, the seed and variant syntax, and a
tiny evaluation end to end on a local Ray: a failing variant recorded as failed while the
rest complete, the results table read back by DuckDB, and a second run that skips what
finished."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from clasp_cli.cli.main import cli
from clasp_cli.errors import InputError
from clasp_cli.sessions.report import paired
from clasp_cli.sessions.spec import parse_seeds, parse_variant
from clasp_cli.sessions.stats import bootstrap_ratio, mcnemar, paired_bootstrap, wilson


def test_wilson_interval_matches_published_values():
    # Newcombe (1998), Table I: 0/10 -> 0 to 0.2775; 1/29 -> 0.0061 to 0.1718
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=5e-5)
    assert wilson(1, 29) == pytest.approx((0.0061, 0.1718), abs=5e-5)
    # the field trial's 23 of 25: "about 75% to 98%"
    low, high = wilson(23, 25)
    assert 0.74 < low < 0.76 and 0.97 < high < 0.99


def test_mcnemar_exact_p_is_the_binomial_tail():
    assert mcnemar(1, 9) == pytest.approx(2 * 11 / 1024)  # P(X <= 1 | 10, 1/2) = 11/1024, two-sided
    assert mcnemar(5, 5) == 1.0 and mcnemar(0, 0) == 1.0


def test_cluster_bootstrap_agrees_with_the_binomial_interval_on_independent_clusters():
    rng = np.random.default_rng(3)
    den = np.full(2000, 10)
    num = rng.binomial(10, 0.3, den.size)  # berries independent: the binomial's interval holds
    p = num.sum() / den.sum()
    half = 1.96 * np.sqrt(p * (1 - p) / den.sum())
    low, high = bootstrap_ratio(num, den, seed=1)
    assert low == pytest.approx(p - half, abs=0.002) and high == pytest.approx(p + half, abs=0.002)
    assert bootstrap_ratio(num, den, seed=1) == (low, high)  # a fixed seed, a fixed interval
    assert bootstrap_ratio([], []) is None


def test_paired_bootstrap_centres_on_the_pooled_difference():
    a = ([8, 9, 7, 10], [10, 10, 10, 10])
    b = ([9, 10, 8, 10], [10, 10, 10, 10])
    point, low, high = paired_bootstrap(*a, *b, seed=0)
    assert point == pytest.approx(0.075)
    # B is never worse on a seed and at most 10 points better: so is every resample
    assert 0.0 <= low <= point <= high <= 0.1 + 1e-12


def test_paired_comparison_says_it_in_a_sentence():
    def rows(variant, grasped):
        out = [{"kind": "session", "status": "ok", "seed": s, "variant": variant} for s in range(len(grasped))]
        for s, gs in enumerate(grasped):
            out += [
                {"kind": "cluster", "seed": s, "stop": 0, "truth_cluster": k, "presented": True, "grasped": g}
                for k, g in enumerate(gs)
            ]
        return out

    a = rows("A", [[True, False], [True, True], [False, False]])
    b = rows("B", [[True, True], [True, True], [True, False]])
    c = paired("A", a, "B", b)
    assert c["success_diff_points"] == pytest.approx(100 * (5 / 6 - 3 / 6))
    assert (c["only_a_grasped"], c["only_b_grasped"], c["clusters_paired"]) == (0, 2, 6)
    assert c["sentence"].startswith("B grasps 33.3 points more than A, 95% CI")
    assert c["sentence"].endswith("on 3 paired seeds")


@pytest.mark.parametrize(
    "text, seeds", [("1000:1003", [1000, 1001, 1002, 1003]), ("5,1,3", [1, 3, 5]), ("1:2,7", [1, 2, 7])]
)
def test_seed_ranges(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["10:1", "a:b", "1:", "-3", "1:999999999"])
def test_bad_seed_ranges_are_one_line(text):
    with pytest.raises(InputError, match="--seeds"):
        parse_seeds(text)


def test_variants_are_named_option_sets_that_cannot_change_the_evaluation():
    v = parse_variant("oracle=--detector oracle --no-side-looks")
    assert (v.name, v.args) == ("oracle", ("--detector", "oracle", "--no-side-looks"))
    for bad in ("noequals", "=--detector oracle", "x=--seed 3", "x=--out /tmp/y", "x='unclosed"):
        with pytest.raises(InputError):
            parse_variant(bad)


def test_a_tiny_evaluation_end_to_end_on_local_ray(tmp_path):
    duckdb = pytest.importorskip("duckdb")
    out = tmp_path / "ev"
    args = ["eval", "harvest", "--seeds", "1:2", "--clusters", "1", "--stops", "1", "--workers", "2"]
    args += ["--variant", "oracle=--detector oracle --no-side-looks", "--variant", "broken=--robot /no/such.yaml"]
    args += ["--out", str(out), "--json"]
    first = CliRunner().invoke(cli, args)
    assert first.exit_code == 0, first.output
    figures = json.loads(first.stdout)
    assert (figures["sessions"], figures["sessions_run"], figures["sessions_skipped"]) == (4, 4, 0)
    assert figures["sessions_failed"] == 2  # the broken variant's two seeds; the oracle's ran
    oracle = figures["variants"]["tifton/oracle"]
    assert oracle["clusters_presented"] >= 1 and oracle["sessions_failed"] == 0
    low, high = oracle["success_ci95"]
    assert low <= oracle["success_rate"] <= high
    # read back by another reader than the one that wrote it
    db = duckdb.connect()
    rows = db.execute(
        f"SELECT variant, kind, status, error FROM read_parquet('{figures['results']}') ORDER BY variant, kind"
    ).fetchall()
    sessions = [r for r in rows if r[1] == "session"]
    assert [r[2] for r in sessions if r[0] == "broken"] == ["failed", "failed"]
    assert all("robot file" in r[3] for r in sessions if r[0] == "broken")
    clusters = db.execute(
        f"SELECT count(*), sum(CAST(grasped AS INT)) FROM read_parquet('{figures['results']}') "
        "WHERE kind = 'cluster' AND presented"
    ).fetchone()
    assert clusters == (oracle["clusters_presented"], oracle["clusters_grasped"])
    for name in ("report.json", "success-tifton.png", "paired-tifton.png", "reasons-tifton.png", "canopy-tifton.png"):
        assert (out / name).is_file()
    # what the arm met in the bush, pooled from the cluster rows
    events = db.execute(
        f"SELECT sum(arm_contacts), count(*) FROM read_parquet('{figures['results']}') "
        "WHERE kind = 'cluster' AND variant = 'oracle'"
    ).fetchone()
    assert oracle["arm_contacts"] == events[0]
    assert oracle["arm_contacts_per_cluster"] == pytest.approx(events[0] / events[1])
    assert 0.0 <= oracle["collateral_lost_frac"] <= 1.0
    # again: the finished sessions are not run again, the failed ones are
    again = json.loads(CliRunner().invoke(cli, args).stdout)
    assert (again["sessions_run"], again["sessions_skipped"], again["sessions_failed"]) == (2, 2, 2)
    assert again["variants"]["tifton/oracle"] == oracle


def test_eval_report_reads_the_results_again_and_refuses_what_is_not_a_table(tmp_path):
    (tmp_path / "results.parquet").write_bytes(b"PAR1 not really")
    r = CliRunner().invoke(cli, ["eval", "report", str(tmp_path)])
    assert r.exit_code != 0 and "not a results table" in str(r.exception or r.output)


def test_sigterm_stops_the_evaluation_and_keeps_what_finished(tmp_path):
    """SIGTERM (or Ctrl-C) mid-evaluation: the sessions not finished are cancelled, those that
    finished are in the results table, the exit code says it (143), and the same command
    resumes without running them again."""
    out = tmp_path / "ev"
    cmd = [sys.executable, "-c", "from clasp_cli.cli.main import main; main()", "eval", "harvest", "--seeds", "1:40"]
    cmd += ["--clusters", "1", "--stops", "1", "--workers", "1", "--variant", "oracle=--detector oracle"]
    cmd += ["--out", str(out), "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while not list(out.glob("sessions/*/result.json")) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    figures = json.loads(stdout)
    assert figures["interrupted"] and 1 <= figures["sessions_run"] < 40
    assert (out / "results.parquet").is_file()
    # the same command on the seeds that finished: nothing runs again
    finished = sorted({int(p.parent.name.split("-")[1]) for p in out.glob("sessions/*/result.json")})
    cmd[cmd.index("1:40")] = ",".join(map(str, finished))
    again = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)
    assert (again["sessions_run"], again["sessions_skipped"]) == (0, len(finished))


def _descends_from(pid: int, ancestor: int) -> bool:
    """Whether `ancestor` is among pid's parents (Linux /proc)."""
    while pid > 1:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return False
        pid = int(stat.rsplit(")", 1)[1].split()[1])  # the field after the state: the parent's pid
        if pid == ancestor:
            return True
    return False


def test_a_worker_killed_mid_session_has_its_session_run_again(tmp_path):
    """SIGKILL to the Ray worker running a session (the out-of-memory killer's way): Ray runs
    the task again in a new worker, and the evaluation ends with every session finished."""
    out = tmp_path / "ev"
    cmd = [sys.executable, "-c", "from clasp_cli.cli.main import main; main()", "eval", "harvest", "--seeds", "1:2"]
    cmd += ["--clusters", "1", "--stops", "1", "--workers", "1", "--variant", "oracle=--detector oracle"]
    cmd += ["--out", str(out), "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline, killed = time.time() + 300, None
    while killed is None and time.time() < deadline and proc.poll() is None:
        if list(out.glob("sessions/*/args.json")):  # a session has begun in a worker
            ps = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True).stdout.splitlines()
            # this evaluation's workers only: another Ray on the machine has its own
            workers = [
                int(line.split()[0])
                for line in ps
                if "ray::run_session" in line and _descends_from(int(line.split()[0]), proc.pid)
            ]
            if workers:
                os.kill(workers[0], signal.SIGKILL)
                killed = workers[0]
        time.sleep(0.2)
    stdout, stderr = proc.communicate(timeout=300)
    assert killed is not None, "no worker was seen running a session"
    assert proc.returncode == 0, stderr
    assert "worker died" in stderr  # Ray's word of it goes to stderr: stdout holds the JSON alone
    figures = json.loads(stdout)
    assert (figures["sessions_run"], figures["sessions_failed"]) == (2, 0)


def test_a_cluster_address_nothing_answers_at_is_one_line():
    r = CliRunner().invoke(cli, ["eval", "harvest", "--seeds", "1", "--address", "127.0.0.1:1", "--clusters", "1"])
    assert isinstance(r.exception, InputError)
    assert "no Ray cluster at 127.0.0.1:1" in str(r.exception)
