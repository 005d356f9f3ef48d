"""Force analysis (SPEC 6) on synthetic traces with known answers, CSV faults, and the sweep."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from clasp_cli.cli.main import cli
from clasp_cli.errors import InputError
from clasp_cli.force.analysis import (
    IMMATURE,
    MATURE,
    TRIAL_COLUMNS,
    analyse,
    detachment_stats,
    fit_curve,
    read_trials,
    recommended_offset,
    repeatability,
    selective_window,
    trial_force,
)
from clasp_cli.paths import project_root
from conftest import assert_figure


def test_trial_force_is_half_the_peak_of_a_50_ms_average():
    t = np.arange(0, 2, 0.01)
    fz = np.where((t > 1.0) & (t < 1.5), 4.0, 0.0)
    fz[50] = 100.0  # a one-sample spike is averaged over 5 samples
    assert trial_force(t, fz) == pytest.approx(max(2.0, 100 / 5 / 2))
    fz[50] = 0.0
    assert trial_force(t, fz) == pytest.approx(2.0)


def test_curve_fit_recovers_a_known_slope_and_saturation():
    offsets = np.repeat(np.arange(5, 55, 5.0), 3)
    forces = np.minimum(0.3 + 0.12 * offsets, 2.7)  # knee at 20 mA
    fit = fit_curve(offsets, forces)
    assert fit["slope_n_per_ma"] == pytest.approx(0.12, rel=1e-6)
    assert fit["saturation_n"] == pytest.approx(2.7, rel=1e-6)
    assert recommended_offset(fit, 1.5) == pytest.approx((1.5 - 0.3) / 0.12)
    assert recommended_offset(fit, 3.0) is None  # beyond what the gripper gives


def test_a_sweep_with_one_offset_is_refused_in_one_line():
    t = np.arange(0, 1, 0.01)
    trials = [
        {"offset_ma": 30, "diameter_mm": 30, "repetition": r, "t": t, "fz": np.full(t.size, 2.0)} for r in range(2)
    ]
    with pytest.raises(InputError, match="30 mm trials have one current offset"):
        analyse(trials)


def test_repeatability_and_window():
    rep = repeatability([10, 10, 20, 20], [1.0, 1.1, 2.0, 2.0])
    assert rep["cv_max"] == pytest.approx(np.std([1.0, 1.1], ddof=1) / 1.05)
    assert rep["cv_mean"] == pytest.approx(rep["cv_max"] / 2)
    w = selective_window(MATURE, IMMATURE)
    assert w["window_n"] == pytest.approx((2.47 - 0.66) - (0.66 + 0.32))  # SPEC 6: about 0.8 N
    # the widest-margin force is as many sds above the mature mean as below the immature mean
    assert (w["target_force_n"] - 0.66) / 0.32 == pytest.approx((2.47 - w["target_force_n"]) / 0.66)


def test_malformed_trial_and_detachment_rows_name_file_and_line(tmp_path):
    (tmp_path / "a.csv").write_text(
        "time_s,fx_n,fy_n,fz_n,tx_nm,ty_nm,tz_nm,offset_ma,diameter_mm,repetition\n"
        "0,0,0,1,0,0,0,5,23,0\n0.01,0,0,oops,0,0,0,5,23,0\n"
    )
    with pytest.raises(InputError, match=r"a\.csv:3"):
        read_trials(tmp_path)
    det = tmp_path / "det.csv"
    det.write_text("maturity,force_n\nmature,0.5\nripe,0.7\n")
    with pytest.raises(InputError, match=r"det\.csv:3"):
        detachment_stats(det)
    det.write_text(
        "maturity,force_n\n"
        + "".join(f"mature,{v}\n" for v in (0.5, 0.7, 0.9))
        + "".join(f"immature,{v}\n" for v in (2.0, 2.5, 3.0))
    )
    stats = detachment_stats(det)
    assert stats["mature"]["mean_n"] == pytest.approx(0.7) and stats["ratio"] == pytest.approx(2.5 / 0.7)


def test_simulated_sweep_reproduces_spec_6_and_reanalyses_from_its_csv(tmp_path):
    out = tmp_path / "sweep"
    result = CliRunner().invoke(
        cli,
        ["force", "sweep", "--diameters", "23,35", "--offsets", "5:40:5", "--reps", "3", "--out", str(out), "--json"],
        catch_exceptions=False,
    )
    s = json.loads(result.stdout)
    for key in ("slope_n_per_ma", "saturation_n", "cv_mean", "cv_max", "window_n", "recommended_offset_ma"):
        assert key in s
    # SPEC 6: 0.09-0.16 N/mA, larger for larger objects; saturation 2.34 N (23 mm) to 3.09 N (35 mm)
    assert 0.07 <= s["slope_n_per_ma"]["23"] < s["slope_n_per_ma"]["35"] <= 0.19
    assert s["saturation_n"]["23"] == pytest.approx(2.34, rel=0.1)
    assert s["saturation_n"]["35"] == pytest.approx(3.09, rel=0.1)
    assert s["cv_mean"] < 0.05
    assert_figure(out / "force.png")
    header = (out / "trials.csv").read_text().splitlines()[0].split(",")
    assert header == list(TRIAL_COLUMNS)
    again = CliRunner().invoke(
        cli, ["force", "analyze", str(out), "--out", str(tmp_path / "re"), "--json"], catch_exceptions=False
    )
    assert json.loads(again.stdout)["slope_n_per_ma"]["23"] == pytest.approx(s["slope_n_per_ma"]["23"])


def test_gripper_test_command_reports_its_outcome(tmp_path):
    result = CliRunner().invoke(
        cli,
        ["gripper", "test", "--site", "lab", "--seed", "1", "--out", str(tmp_path / "g"), "--json"],
        catch_exceptions=False,
    )
    s = json.loads(result.stdout)
    for key in (
        "termination",
        "duration_s",
        "mature_detached",
        "mature_total",
        "immature_detached",
        "immature_total",
        "berries_per_min",
    ):
        assert key in s
    assert s["termination"] in ("current", "vision", "stalled", "time limit") or s["termination"].startswith("fault: ")
    assert s["transitions"][0]["to"] == "close"
    assert 0 <= s["mature_detached"] <= s["mature_total"]


def test_selective_setpoint_from_a_sweep_spares_immature_berries(tmp_path):
    """Issue 7's target: with the shipped sweep's recommendation by cluster width, on every
    hand-aligned lab cluster of five seeds, >= 90% of mature berries come off and <= 5% of
    immature ones do. The throughput is calibrated under SPEC 5.4's own termination (no stop
    on a stalled harvest); the stall stop takes nothing more off and only ends sooner."""

    def survey(name: str, site: str) -> dict:
        args = ["gripper", "selectivity", "--site", site, "--seeds", "1:5", "--out", str(tmp_path / name), "--json"]
        s = json.loads(CliRunner().invoke(cli, args, catch_exceptions=False).stdout)
        rows = (tmp_path / name / "clusters.csv").read_text().splitlines()
        assert len(rows) == 1 + s["clusters"] and assert_figure(tmp_path / name / "selectivity.png") is None
        return s

    published = tmp_path / "lab-published.yaml"
    text = (project_root() / "calib/sites/lab.yaml").read_text()
    published.write_text(text.replace("gripper_controller: {}", "gripper_controller: {vision_stall_checks: 0}"))
    for s in (survey("sel", "lab"), survey("published", str(published))):
        assert s["mature_total"] > 80 and s["immature_total"] > 100  # enough berries for the shares to mean something
        assert s["mature_detached"] / s["mature_total"] >= 0.90
        assert s["immature_detached"] / s["immature_total"] <= 0.05
    default, spec = (json.loads((tmp_path / n / "summary.json").read_text()) for n in ("sel", "published"))
    # calibrated to the field's hand-aligned 32 berries/min (SPEC 7) on tifton; lab clusters
    # are alike: "about 32" is within a third of it
    assert 32 / 1.33 < spec["berries_per_min"] < 32 * 1.33
    assert "stalled" not in spec["terminations"]
    assert default["berries_per_min"] >= spec["berries_per_min"]
    assert default["mature_detached"] >= spec["mature_detached"] - 2


def test_hands_on_commands_and_pose_grid(tmp_path):
    closed = json.loads(CliRunner().invoke(cli, ["gripper", "close", "--json"], catch_exceptions=False).stdout)
    opened = json.loads(CliRunner().invoke(cli, ["gripper", "open", "--json"], catch_exceptions=False).stdout)
    assert min(closed["finger_position_mm"]) > 20 and max(opened["finger_position_mm"]) < 1
    assert min(closed["finger_current_ma"]) > max(opened["finger_current_ma"])  # squeezing the sphere draws current
    result = CliRunner().invoke(
        cli,
        [
            "force",
            "sweep",
            "--diameters",
            "30",
            "--offsets",
            "10,30",
            "--reps",
            "2",
            "--pose-grid",
            "--out",
            str(tmp_path / "pg"),
            "--json",
        ],
        catch_exceptions=False,
    )
    grid = json.loads(result.stdout)["pose_grid"]
    assert np.array(grid["force_n"]).shape == (5, 5) and assert_figure(tmp_path / "pg" / "pose_grid.png") is None


HEADER = ",".join(TRIAL_COLUMNS) + "\n"


@pytest.mark.parametrize(
    "content, expected",
    [
        (HEADER.encode(), "a header but no trials"),  # it succeeded with an empty summary
        (  # a constant time_s: a ZeroDivisionError traceback before
            (HEADER + "".join(f"0,0,0,{f},0,0,0,{o},23,0\n" for o in (5, 10) for f in (1, 2))).encode(),
            "time_s must increase",
        ),
        (b"\xff\xfe" + HEADER.encode(), "not UTF-8 text"),
    ],
)
def test_degenerate_trial_files_are_one_clear_error(tmp_path, content, expected):
    (tmp_path / "t.csv").write_bytes(content)
    with pytest.raises(InputError, match=expected):
        analyse(read_trials(tmp_path))


@pytest.mark.parametrize(
    "rows",
    [
        ["mature,0.5", "mature,0.7"],  # one maturity
        ["mature,0.5", "mature,0.5", "immature,2.0", "immature,2.4"],  # no spread
        ["mature,0", "mature,0", "immature,2.0", "immature,2.4"],  # a zero mean
    ],
)
def test_detachment_statistics_on_degenerate_data_say_why_there_is_no_window(tmp_path, rows):
    det = tmp_path / "det.csv"
    det.write_text("maturity,force_n\n" + "\n".join(rows) + "\n")
    stats = detachment_stats(det)
    assert "window_n" not in stats and "two or more forces of each maturity" in stats["window_note"]
    res = CliRunner().invoke(cli, ["force", "detach", str(det)])
    assert res.exit_code == 0 and "two or more forces" in res.output
