"""Dexterity (SPEC 3): reach against the closed-form shell, chains whose S(P) is known
analytically, convergence, the equal-area disc, and the command."""

import copy
import json
import math

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from clasp_cli import _native
from clasp_cli.cli.main import cli
from clasp_cli.robot import load_robot
from clasp_cli.robot.dexterity import (
    DexteritySettings,
    compute_map,
    lambert_disc,
    lambert_disc_inverse,
    reach,
    summarise,
    weighted_quantile,
)
from conftest import ROOT, assert_figure, spec_frames

GOOD = yaml.safe_load((ROOT / "calib" / "robot.yaml").read_text())
PIVOT_MM = np.array([0.0, 0.0, 232.78])  # SPEC 1.1: d1, on the base axis


def variant(tmp_path, name, change):
    doc = copy.deepcopy(GOOD)
    change(doc["joints"])
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return load_robot(path)


def wrist_at_centre(joints, roll=(0, 0), pitch=(-30, 30), spin=(-180, 180)):
    """TCP at the wrist centre (a4 = d6 = 0): the shoulder does not move as the wrist turns."""
    joints[3].update(a_mm=0, lower_deg=roll[0], upper_deg=roll[1])
    joints[4].update(lower_deg=pitch[0], upper_deg=pitch[1])
    joints[5].update(d_mm=0, lower_deg=spin[0], upper_deg=spin[1])


POSITIONS = np.array([[0.9, 0.9], [1.05, 0.6], [0.6, 1.2]])


def test_reach_against_the_closed_form_shell(robot):
    r = reach(robot, DexteritySettings())
    # Neutral wrist: SPEC 1.1's figures, and the independent DH at both extension limits.
    ends = [np.linalg.norm(spec_frames([0, 0, d3, 0, 0, 0])[-1][:3, 3] - PIVOT_MM) for d3 in (0, 396)]
    assert r["neutral_min_m"] * 1000 == pytest.approx(ends[0], abs=1e-6)
    assert r["neutral_max_m"] * 1000 == pytest.approx(ends[1], abs=1e-6)
    assert 936 < ends[0] < 938 and 1332 < ends[1] < 1334
    # Articulated: brute force over wrist postures and the extension with the independent DH.
    dists = [
        np.linalg.norm(spec_frames([0, 0, d3, th4, th5, 0])[-1][:3, 3] - PIVOT_MM)
        for th4 in np.linspace(-30, 30, 13)
        for th5 in np.linspace(-60, 20, 17)
        for d3 in np.linspace(0, 396, 23)
    ]
    assert r["min_m"] * 1000 == pytest.approx(min(dists), abs=2.0)
    assert r["max_m"] * 1000 == pytest.approx(max(dists), abs=2.0)
    assert r["min_m"] < r["neutral_min_m"]  # wrist articulation brings the minimum reach in


def test_spherical_wrist_free_enough_achieves_every_direction(tmp_path):
    robot = variant(tmp_path, "spherical", lambda j: wrist_at_centre(j, roll=(-180, 180), pitch=(-180, 180)))
    s = DexteritySettings(directions=1500, wrist_step_rad=math.radians(6))
    ok, rho = _native.dexterity_cells(robot.chain, POSITIONS, _native.fibonacci_hemisphere(s.directions), s.native())
    assert ok.all()
    assert np.all(rho > 0.995)


def test_single_wrist_axis_has_measure_zero(tmp_path):
    robot = variant(tmp_path, "spin_only", lambda j: wrist_at_centre(j, roll=(0, 0), pitch=(0, 0)))
    s = DexteritySettings(directions=2000)
    ok, rho = _native.dexterity_cells(robot.chain, POSITIONS, _native.fibonacci_hemisphere(s.directions), s.native())
    assert ok.all()
    assert np.all(rho == 0.0)


@pytest.mark.parametrize("span_deg", [60, 120])
def test_one_pitch_axis_with_full_spin_gives_span_over_180(tmp_path, span_deg):
    # z_T sweeps an arc of `span` on a great circle; s is achievable iff s is normal to some z
    # of the arc, i.e. iff its projection angle on that plane, plus 90 deg, falls in the arc:
    # rho = span / 180 exactly. A nearest-bin count would come out higher.
    half = span_deg / 2
    robot = variant(tmp_path, f"pitch{span_deg}", lambda j: wrist_at_centre(j, pitch=(-half, half)))
    s = DexteritySettings(directions=4000)
    ok, rho = _native.dexterity_cells(robot.chain, POSITIONS, _native.fibonacci_hemisphere(s.directions), s.native())
    assert ok.all()
    assert np.allclose(rho, span_deg / 180, atol=0.004)


def test_rho_converges_as_the_sampling_grows(robot):
    levels = [(1000, 3.0), (4000, 1.5), (16000, 0.75), (64000, 0.375)]
    rhos = []
    for n, step in levels:
        s = DexteritySettings(directions=n, wrist_step_rad=math.radians(step))
        rhos.append(_native.dexterity_cells(robot.chain, POSITIONS, _native.fibonacci_hemisphere(n), s.native())[1])
    rhos = np.array(rhos)
    gaps = np.abs(rhos[:-1] - rhos[-1]).mean(axis=1)
    assert gaps[1] < 0.005 and gaps[2] < gaps[0]
    assert np.all((rhos >= 0) & (rhos <= 1))


def test_deterministic_whatever_the_threads(robot):
    dirs = _native.fibonacci_hemisphere(800)
    cells = np.array([[r, z] for r in (0.5, 0.8, 1.1) for z in (0.4, 0.8, 1.2)])
    results = []
    for threads in (1, 2, 2):
        s = DexteritySettings(directions=800, wrist_step_rad=math.radians(3), threads=threads)
        results.append(_native.dexterity_cells(robot.chain, cells, dirs, s.native()))
    for ok, rho in results[1:]:
        assert np.array_equal(ok, results[0][0]) and np.array_equal(rho, results[0][1])


def test_map_cells_are_in_range_and_inside_the_shell(robot):
    s = DexteritySettings(grid_m=0.1, directions=500, wrist_step_rad=math.radians(3))
    m = compute_map(robot, s)
    r = reach(robot, s)
    RR, ZZ = m.positions()
    dist = np.hypot(RR - m.pivot_m[0], ZZ - m.pivot_m[2])
    assert m.reachable.sum() > 20
    assert np.all(dist[m.reachable] >= r["min_m"] - 1e-9) and np.all(dist[m.reachable] <= r["max_m"] + 1e-9)
    rho = m.rho[m.reachable]
    assert np.all((rho >= 0) & (rho <= 1))
    assert np.all(np.isnan(m.rho[~m.reachable]))
    summary = summarise(robot, m)
    assert summary["rho_q1"] <= summary["rho_median"] <= summary["rho_q3"]
    # Volume swept about the base axis: cell by cell, azimuth range x R x cell area.
    lo, hi = robot.limits
    assert summary["volume_m3"] == pytest.approx(((hi[0] - lo[0]) * RR[m.reachable] * 0.1**2).sum())


def test_weighted_quantile_known_answers():
    v = np.array([1.0, 2.0, 3.0, 4.0])
    assert weighted_quantile(v, np.ones(4), 0.5) == pytest.approx(2.5)
    # all weight on the value 4: every quantile is (nearly) 4
    assert weighted_quantile(v, np.array([1e-9, 1e-9, 1e-9, 1.0]), 0.5) == pytest.approx(4.0, abs=1e-6)


def test_lambert_disc_is_equal_area_and_invertible():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(200000, 3))
    centre = np.array([0.3, -0.2, 0.9])
    xy = lambert_disc(d, centre)
    r = np.hypot(xy[:, 0], xy[:, 1])
    assert r.max() <= 1 + 1e-12
    # uniform directions land uniformly on the disc: the share within radius r is r^2
    for radius in (0.3, 0.5, 0.8):
        assert np.mean(r <= radius) == pytest.approx(radius**2, abs=0.005)
    # along the centre -> 0; perpendicular -> the rim
    assert np.allclose(lambert_disc(centre[None, :], centre), 0)
    perp = np.cross(centre, [1.0, 0, 0])
    assert np.hypot(*lambert_disc(perp[None, :], centre)[0]) == pytest.approx(1.0)
    back = lambert_disc_inverse(xy[:1000], centre)
    dn = d[:1000] / np.linalg.norm(d[:1000], axis=1, keepdims=True)
    assert np.allclose(np.abs(np.sum(back * dn, axis=1)), 1.0, atol=1e-9)  # same axis, up to sign


def test_dexterity_command_writes_map_summary_and_figure(tmp_path):
    out = tmp_path / "run"
    result = CliRunner().invoke(
        cli,
        ["dexterity", "--grid-mm", "100", "--directions", "400", "--wrist-step-deg", "4", "--out", str(out), "--json"],
        catch_exceptions=False,
    )
    summary = json.loads(result.stdout)
    for key in (
        "volume_m3",
        "reach_min_mm",
        "reach_max_mm",
        "reach_neutral_min_mm",
        "rho_median",
        "rho_q1",
        "rho_q3",
        "frac_rho_gt_20",
        "region_inner_mean",
        "region_low_mean",
        "rho_uncertainty_pp",
        "cells_reachable",
        "seconds",
    ):
        assert key in summary
    with np.load(out / "map.npz") as npz:
        assert {"R_m", "Z_m", "reachable", "rho"} <= set(npz.files)
        assert npz["reachable"].sum() == summary["cells_reachable"]
    assert json.loads((out / "summary.json").read_text())["volume_m3"] == summary["volume_m3"]
    assert (out / "dexterity.png").stat().st_size > 10_000
    args = json.loads((out / "args.json").read_text())  # the arguments, saved before the work
    assert args["grid_mm"] == 100 and args["directions"] == 400


def test_dexterity_compare_and_at(tmp_path):
    doc = copy.deepcopy(GOOD)
    doc["joints"][2]["upper_mm"] = 600  # a longer extension
    longer = tmp_path / "longer.yaml"
    longer.write_text(yaml.safe_dump(doc))
    result = CliRunner().invoke(
        cli,
        [
            "dexterity",
            "--grid-mm",
            "150",
            "--directions",
            "300",
            "--wrist-step-deg",
            "5",
            "--compare",
            str(longer),
            "--out",
            str(tmp_path / "cmp"),
            "--json",
        ],
        catch_exceptions=False,
    )
    out = json.loads(result.stdout)
    assert out["compare"]["reach_max_mm"] > out["reach_max_mm"] + 150
    with np.load(tmp_path / "cmp" / "map_compare.npz") as npz:  # the second robot's map: it reaches further
        assert npz["R_m"][npz["reachable"]].max() * 1000 > out["reach_max_mm"]
    result = CliRunner().invoke(
        cli,
        ["dexterity", "at", "900", "900", "--directions", "1000", "--out", str(tmp_path / "at"), "--json"],
        catch_exceptions=False,
    )
    at = json.loads(result.stdout)
    assert at["reachable"] and 0.2 < at["rho"] < 0.5 and at["rho_uncertainty_pp"] < 2
    assert_figure(tmp_path / "at" / "disc.png")
    far = json.loads(
        CliRunner()
        .invoke(cli, ["dexterity", "at", "3000", "0", "--directions", "100", "--out", str(tmp_path / "far"), "--json"])
        .stdout
    )
    assert not far["reachable"] and far["rho"] == 0


def test_bad_mark_is_one_clear_error(tmp_path, capsys):
    from clasp_cli.cli import main

    with pytest.raises(SystemExit) as e:
        main(["dexterity", "--grid-mm", "200", "--directions", "50", "--mark", "900;800", "--out", str(tmp_path)])
    assert e.value.code == 2
    assert "--mark takes R,Z in mm" in capsys.readouterr().err
