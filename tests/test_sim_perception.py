"""Perception on simulated frames: the oracle detector's rates, the global stage's candidates
and the local stage's estimate of a scanned cluster, against the simulator's truth."""

import numpy as np
import pytest

from clasp_cli.errors import InputError
from clasp_cli.sim.render import cluster_visibility


def test_oracle_detector_misses_and_confuses_at_its_rates(global_frame):
    from clasp_cli.perception.oracle import OracleDetector, OracleRates

    labels = global_frame.extra["labels"]
    truth = {lab.berry: lab.mature for lab in labels}
    kept = confused = 0
    trials = 40
    det = OracleDetector(
        OracleRates(miss_mature=0.2, miss_immature=0.2, confuse_mature=0.1, confuse_immature=0.1), seed=3
    )
    for _ in range(trials):
        found = det.detect(global_frame)
        kept += len(found)
        confused += sum(d.cls != int(truth[d.berry]) for d in found)
    n = trials * len(labels)
    assert kept / n == pytest.approx(0.8, abs=0.03)
    assert confused / n == pytest.approx(0.1, abs=0.02)
    perfect = OracleDetector(OracleRates(0, 0, 0, 0)).detect(global_frame)
    assert [d.box for d in perfect] == [lab.box for lab in labels]
    with pytest.raises(InputError):
        OracleRates(miss_mature=0.9, confuse_mature=0.2)


def test_global_stage_finds_the_clusters_the_global_camera_sees(world, global_frame):
    from clasp_cli.perception.global_stage import candidate_recall, detection_points, global_candidates
    from clasp_cli.perception.oracle import OracleDetector, OracleRates

    dets = OracleDetector(OracleRates(0, 0, 0, 0)).detect(global_frame)
    pts, used = detection_points(global_frame, [d.box for d in dets])
    truth = np.array([world.field.berries[dets[k].berry].p for k in used])
    err = np.linalg.norm(pts - truth, axis=1)
    assert np.median(err) < 0.03  # at ~1.4 m from the ZED 2: SPEC 7 reports ~25 mm RMSE at 1.5 m
    # Candidates are regions of mature berries (SPEC 5.1): the reference is every cluster seen
    # by the global camera that shows a labelled mature berry.
    cands = global_candidates(global_frame, OracleDetector(seed=1).detect(global_frame))
    seen = cluster_visibility(world.field, global_frame.extra["labels"])
    with_mature = {lab.cluster for lab in global_frame.extra["labels"] if lab.mature}
    reference = [c.centroid for c in world.field.clusters if seen[c.id] and c.id in with_mature]
    assert len(reference) >= 2
    assert candidate_recall(cands, reference) >= 0.7


def test_local_stage_estimates_the_scanned_cluster(robot, tifton):
    """One eye-in-hand view at the scan pose: a cluster estimate near the scanned cluster's
    true centroid (issue 6's targets, 5 mm and 10 deg, are not met yet: see the issue note)."""
    import collections

    from clasp_cli.perception.local_stage import berry_centres, local_clusters
    from clasp_cli.perception.oracle import OracleDetector, OracleRates
    from clasp_cli.sim.snapshot import take_snapshot

    for stop in range(6):  # the first stop whose scanned cluster shows 4 berries through the leaves
        snap = take_snapshot(robot, tifton, seed=77, stop=stop)
        frame = snap.frames["eye_in_hand"]
        if sum(lab.cluster == snap.eye_in_hand_target for lab in frame.extra["labels"]) >= 4:
            break
    else:
        pytest.fail("no scan view shows 4 berries of its cluster")
    dets = OracleDetector(OracleRates(0, 0, 0, 0)).detect(frame)
    centres, used, _ = berry_centres(frame, [d.box for d in dets])
    base = centres @ frame.T_base_cam[:3, :3].T + frame.T_base_cam[:3, 3]
    truth_p = np.array([snap.world.field.berries[dets[k].berry].p for k in used])
    assert np.median(np.linalg.norm(base - truth_p, axis=1)) < 0.008  # ~0.3 m from the D435
    found = local_clusters(frame, dets)
    best = None
    for lc in found:
        cid = collections.Counter(snap.world.field.berries[dets[k].berry].cluster for k in lc.detections).most_common(
            1
        )[0][0]
        if cid == snap.eye_in_hand_target:
            best = lc
    assert best is not None
    truth = snap.world.field.clusters[snap.eye_in_hand_target]
    assert np.linalg.norm(best.shape.centroid - truth.centroid) < 0.04
    assert np.isclose(np.linalg.norm(best.shape.axis), 1.0)
