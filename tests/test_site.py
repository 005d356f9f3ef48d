"""Site files: every section checked at load, with file, key and reason; the force sweep a
site names; the grip width's weighing of an estimate against the row's survey."""

import copy
import re

import pytest
import yaml

from clasp_cli.config import Spread
from clasp_cli.errors import ConfigError
from clasp_cli.force.setpoint import GripWidth
from clasp_cli.site import load_site
from conftest import ROOT

TIFTON = yaml.safe_load((ROOT / "calib" / "sites" / "tifton.yaml").read_text())


@pytest.mark.parametrize(
    "change, expected",
    [
        (lambda d: d["canopy"].pop("depth_m"), ["canopy", "missing key 'depth_m'"]),
        (
            lambda d: d["canopy"].__setitem__("leaf_densty_per_m3", 5),
            ["canopy", "unknown key 'leaf_densty_per_m3'", "leaf_density_per_m3"],
        ),
        (lambda d: d["cultivars"][1].__setitem__("share", 0.9), ["cultivars", "add up to"]),
        (
            lambda d: d["cultivars"][0]["berries_per_cluster"].__setitem__("min", 40),
            ["cultivars[0].berries_per_cluster", "'min' (40) is greater"],
        ),
        (lambda d: d["light"].__setitem__("hours", [20, 7]), ["light", "hours"]),
        (
            lambda d: d["cameras"]["global"].__setitem__("xyz_m", [1, 2]),
            ["cameras.global", "'xyz_m' must be a list of 3"],
        ),
        (lambda d: d.__setitem__("kind", "orchard"), ["'kind' must be one of"]),
        (lambda d: d["grip_width_mm"].__setitem__("estimate_sd", 0), ["grip_width_mm", "must be above 0"]),
        (
            lambda d: d["grip_width_mm"].__setitem__("estimate_bias", "-1.7"),
            ["grip_width_mm", "'estimate_bias' must be a finite number"],
        ),
        (  # the controller's table is checked at load, before anything moves, not at the first grasp
            lambda d: d.__setitem__("gripper_controller", {"harvest_ofset_ma": 30}),
            ["gripper_controller", "unknown key 'harvest_ofset_ma'", "did you mean 'harvest_offset_ma'"],
        ),
        (
            lambda d: d.__setitem__("gripper_controller", {"current_offset_ma": 1e6}),
            ["gripper_controller", "'current_offset_ma' = 1e+06 is outside"],
        ),
        (lambda d: d["canopy"].pop("mechanics"), ["canopy", "missing key 'mechanics'"]),
        (
            lambda d: d["canopy"]["mechanics"].__setitem__("cane_modulus_gpa", 1500),
            ["canopy.mechanics", "'cane_modulus_gpa' = 1500 is outside"],  # MPa written as GPa
        ),
        (
            lambda d: d["canopy"]["mechanics"].__setitem__("cane_segments", 5.5),
            ["canopy.mechanics", "'cane_segments' must be a whole number"],
        ),
        (
            lambda d: d["canopy"]["mechanics"].__setitem__("arm_contact_treshold_n", 3),
            ["canopy.mechanics", "unknown key 'arm_contact_treshold_n'", "arm_contact_threshold_n"],
        ),
        (lambda d: d["detector"].__setitem__("slice_px", {"global": 8}), ["detector.slice_px", "'global'"]),
        (lambda d: d["detector"].__setitem__("slice_px", {"zed": 320}), ["detector.slice_px", "unknown key 'zed'"]),
    ],
)
def test_malformed_site_files_name_file_key_and_reason(tmp_path, change, expected):
    doc = copy.deepcopy(TIFTON)
    change(doc)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError) as err:
        load_site(path)
    assert str(path) in str(err.value)
    for part in expected:
        assert part in str(err.value)


@pytest.mark.parametrize(
    "content, expected",
    [
        (b"\x89PNG\r\n\x1a\n\x00\xff", "not a JSON force sweep summary"),
        (b'{"recommended_offset_ma": {"30": "ten"}}', "'30': 'ten' is not an offset"),
        (b'{"recommended_offset_ma": {"thirty": 10}}', "'thirty' is not a diameter"),
        (b'{"recommended_offset_ma": {"30": null}}', "recommends no offset for any diameter"),
        (b"[1, 2]", "needs a 'recommended_offset_ma' mapping"),
    ],
)
def test_a_garbage_force_sweep_named_by_the_site_fails_at_load(tmp_path, content, expected):
    sweep = tmp_path / "sweep.json"
    sweep.write_bytes(content)
    doc = copy.deepcopy(TIFTON)
    doc["force_sweep"] = str(sweep)
    path = tmp_path / "site.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=re.escape(expected)) as err:
        load_site(path)
    assert str(sweep) in str(err.value)


def test_the_sites_controller_tables_are_the_defaults_they_do_not_change(tifton):
    from clasp_cli.control.gripper import GripperParams

    assert tifton.gripper == GripperParams() and load_site("lab").gripper == GripperParams()
    assert tifton.sweep.offset_a(0.030) == pytest.approx(tifton.sweep.offsets_ma[1] * 1e-3)  # a swept diameter


def test_grip_width_weighs_the_estimate_against_the_survey_by_precision(tifton):
    g = tifton.grip_width
    # equally precise: halfway; an estimate four times as uncertain: 1/17 of the way to it
    half = GripWidth(Spread(0.032, 0.002), 0.002)
    assert half.for_estimate(0.020) == pytest.approx(0.026)
    far = GripWidth(Spread(0.032, 0.002), 0.008)
    assert far.for_estimate(0.015) == pytest.approx(0.032 - 0.017 / 17)
    # a perception that reads 2 mm narrow on average: its 20 mm is a 22 mm cluster, halfway to 32
    narrow = GripWidth(Spread(0.032, 0.002), 0.002, -0.002)
    assert narrow.for_estimate(0.020) == pytest.approx(0.027)
    # tifton's: its survey is more precise than one scan, so a 17 mm estimate (a few berries
    # seen) is read between the two, nearer the row's 32 mm
    assert g.survey_m.sd < g.estimate_sd_m
    assert (0.017 + g.survey_m.mean) / 2 < g.for_estimate(0.017) < g.survey_m.mean


def test_a_site_file_that_is_not_text_is_one_clear_error(tmp_path):
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"name: tifton\n\xff\xfe\x00\x89PNG")
    with pytest.raises(ConfigError, match="not UTF-8 text") as err:
        load_site(path)
    assert str(path) in str(err.value)


def test_yaml_aliases_are_refused_before_they_expand(tmp_path):
    """A 'billion laughs' of nested aliases hung the loader (the robot file's name was one)."""
    import time

    bomb = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi")
    )
    path = tmp_path / "bomb.yaml"
    path.write_text(bomb + "name: *i\n")
    start = time.monotonic()
    with pytest.raises(ConfigError, match="YAML aliases"):
        load_site(path)
    assert time.monotonic() - start < 1.0


def test_a_camera_with_no_focal_length_is_refused_at_load(tmp_path):
    """fx = fy = 0 was a ZeroDivisionError after a run folder had been made."""
    from clasp_cli.devices.camera_model import load_camera_model

    doc = yaml.safe_load((ROOT / "calib" / "cameras" / "d435.yaml").read_text())
    doc["fx"] = doc["fy"] = 0
    (tmp_path / "flat.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=r"'fx' = 0 is outside"):
        load_camera_model("flat", tmp_path)
