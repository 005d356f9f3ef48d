"""`clasp perceive` on a simulated stop, PLY clouds, and frames with no usable depth."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from clasp_cli.cli.main import cli
from clasp_cli.devices.ports import CameraFrame, Intrinsics
from clasp_cli.errors import InputError
from clasp_cli.perception.detections import Detection
from clasp_cli.perception.local_stage import local_clusters
from clasp_cli.perception.ply import read_ply, write_ply

KEYS = (
    "clusters",
    "candidate_recall",
    "candidate_precision",
    "local_detect_rate",
    "centroid_err_mm_median",
    "centroid_err_mm_p90",
    "axis_err_deg_median",
    "axis_err_deg_p90",
    "planned",
    "rejected",
)


def test_perceive_scores_a_stop_against_ground_truth(tmp_path):
    out = tmp_path / "p"
    res = CliRunner().invoke(
        cli,
        [
            "perceive",
            "--site",
            "tifton",
            "--seed",
            "3",
            "--stops",
            "1",
            "--detector",
            "oracle",
            "--out",
            str(out),
            "--json",
        ],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    assert all(k in s for k in KEYS)
    assert s["clusters"] >= 1 and 0 < s["candidate_recall"] <= 1 and 0 < s["candidate_precision"] <= 1
    # the oracle at SPEC 4's rates and a 3-frame look: errors of the order the field trial's camera gives at 0.3 m
    assert s["centroid_err_mm_median"] < 25 and s["axis_err_deg_median"] < 45
    # the width's bias, as the site's grip_width_mm.estimate_bias takes it: the scans' mean error
    widths = [scan["width_err_mm"] for scan in s["scans"] if scan["width_err_mm"] is not None]
    assert s["width_err_mm_mean"] == pytest.approx(np.mean(widths))
    for scan in s["scans"]:
        if scan["ply"]:
            cloud = read_ply(out / scan["ply"])
            assert cloud.shape[1] == 3 and len(cloud) >= 3
    for f in ("scan.png", "cloud.png", "errors.png"):
        assert (out / f).stat().st_size > 0


def test_ply_round_trip_and_garbage(tmp_path):
    p = np.random.default_rng(0).normal(size=(20, 3))
    write_ply(tmp_path / "c.ply", p)
    assert np.allclose(read_ply(tmp_path / "c.ply"), p, atol=1e-6)
    write_ply(tmp_path / "empty.ply", np.zeros((0, 3)))
    assert read_ply(tmp_path / "empty.ply").shape == (0, 3)
    (tmp_path / "bad.ply").write_text("ply\nnot a header\n")
    with pytest.raises(InputError, match="not an ASCII PLY"):
        read_ply(tmp_path / "bad.ply")


@pytest.mark.parametrize("depth", [np.full((360, 640), np.nan, np.float32), np.zeros((360, 640), np.float32) * np.nan])
def test_a_frame_without_depth_gives_no_cluster_not_an_error(depth):
    frame = CameraFrame(
        0.0, np.zeros((360, 640, 3), np.uint8), depth, Intrinsics(640, 360, 460.0, 460.0, 320.0, 180.0), np.eye(4)
    )
    dets = [Detection((100 + 12 * k, 100, 110 + 12 * k, 110), 1, 0.9, k) for k in range(5)]
    assert local_clusters(frame, dets) == []
    assert local_clusters(frame, []) == []
