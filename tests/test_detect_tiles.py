"""`clasp detect tile`: tiles cover each frame, labels follow the pixels they mark into every
tile, cut boxes follow the kept-area rule, the test split stays whole."""

import json

import numpy as np
import pytest
import yaml
from PIL import Image

from clasp_cli.cli import main
from clasp_cli.data.labels import read_boxes
from clasp_cli.data.tiles import crop_boxes, tile_dataset, tile_origins


@pytest.mark.parametrize("length,size,overlap", [(640, 320, 64), (360, 320, 64), (1280, 320, 0), (1000, 333, 50)])
def test_tiles_cover_the_frame_with_the_overlap(length, size, overlap):
    xs = tile_origins(length, size, overlap)
    assert xs[0] == 0 and xs[-1] + size == length
    assert all(b - a <= size - overlap for a, b in zip(xs, xs[1:]))  # neighbours overlap enough
    assert len(xs) == 1 or len(set(xs)) == len(xs)


def test_a_short_side_is_one_tile():
    assert tile_origins(200, 320, 64) == [0]


def test_cut_boxes_follow_the_kept_area_rule():
    boxes = np.array(
        [
            [10, 10, 30, 30],  # inside
            [90, 10, 130, 30],  # 25% inside a 100-px window: dropped
            [70, 10, 110, 30],
        ]
    )  # 75% inside: kept, clipped
    b, c = crop_boxes(boxes.astype(float), np.array([0, 1, 1]), 0, 0, 100, 100, 0.5)
    assert c.tolist() == [0, 1]
    assert b[1].tolist() == [70, 10, 100, 30]


def _square_dataset(root, rng):
    """Frames of grey noise with bright squares whose labels say where they are."""
    for split in ("train", "val", "test"):
        (root / "images" / split).mkdir(parents=True)
        (root / "labels" / split).mkdir(parents=True)
        for k in range(2):
            img = rng.integers(0, 60, (360, 640, 3), dtype=np.uint8)
            lines = []
            for _ in range(12):
                w, h = rng.integers(8, 30, 2)
                x0, y0 = rng.integers(0, 640 - w), rng.integers(0, 360 - h)
                img[y0 : y0 + h, x0 : x0 + w] = 255
                lines.append(f"{k % 2} {(x0 + w / 2) / 640} {(y0 + h / 2) / 360} {w / 640} {h / 360}")
            Image.fromarray(img).save(root / "images" / split / f"f{k}.png")
            (root / "labels" / split / f"f{k}.txt").write_text("\n".join(lines) + "\n")
    (root / "data.yaml").write_text(
        yaml.safe_dump(
            {
                "path": str(root),
                "train": "images/train",
                "val": "images/val",
                "test": "images/test",
                "names": {0: "immature", 1: "mature"},
            }
        )
    )


@pytest.mark.parametrize("scale,tiles_per_frame", [(1.0, 3 * 2), (2.0, 5 * 3)])
def test_labels_mark_the_same_pixels_in_every_tile(tmp_path, scale, tiles_per_frame):
    _square_dataset(tmp_path / "ds", np.random.default_rng(3))
    rep = tile_dataset([(tmp_path / "ds", scale)], tmp_path / "tiles", size=320, overlap=64, min_kept=0.5)
    assert rep.tiles == {"train": 2 * tiles_per_frame, "val": 2 * tiles_per_frame} and not rep.problems
    assert rep.images == {"train": 2, "val": 2, "test": 2}
    for tile in (tmp_path / "tiles/images/train").iterdir():
        with Image.open(tile) as im:
            img = np.asarray(im.convert("L")).astype(float)
            assert im.size == (320, 320)
        boxes, _ = read_boxes(tmp_path / "tiles/labels/train" / f"{tile.stem}.txt", 320, 320)
        for x0, y0, x1, y1 in np.round(boxes).astype(int):
            assert img[y0:y1, x0:x1].mean() > 200  # a labelled box is bright (JPEG-blurred) square
    doc = yaml.safe_load((tmp_path / "tiles/data.yaml").read_text())
    assert doc["names"] == {0: "immature", 1: "mature"} and doc["path"] == str((tmp_path / "tiles").resolve())
    with Image.open(tmp_path / "tiles/images/test/f0.png") as im:
        assert im.size == (640, 360)  # the test split is whole frames


def test_tile_command_refuses_an_existing_folder_and_writes_a_report(tmp_path, capsys):
    _square_dataset(tmp_path / "ds", np.random.default_rng(4))
    main(["detect", "tile", str(tmp_path / "ds"), "--out", str(tmp_path / "t"), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["instances"]["train"] >= 24  # every square lands whole in some tile
    assert json.loads((tmp_path / "t/tile_report.json").read_text())["tiles"] == out["tiles"]
    with pytest.raises(SystemExit):
        main(["detect", "tile", str(tmp_path / "ds"), "--out", str(tmp_path / "t")])
    assert "already exists" in capsys.readouterr().err


def test_two_datasets_at_their_own_scales_share_one_tiled_set(tmp_path, capsys):
    _square_dataset(tmp_path / "a", np.random.default_rng(5))
    _square_dataset(tmp_path / "b", np.random.default_rng(6))
    main(
        [
            "detect",
            "tile",
            str(tmp_path / "a"),
            str(tmp_path / "b"),
            "--scale",
            "1,2",
            "--out",
            str(tmp_path / "t"),
            "--json",
        ]
    )
    rep = json.loads(capsys.readouterr().out)
    assert rep["tiles"] == {"train": 2 * 6 + 2 * 15, "val": 2 * 6 + 2 * 15}
    doc = yaml.safe_load((tmp_path / "t/data.yaml").read_text())
    assert "test" not in doc  # frames that want different input sizes: each evaluated on its own
    with pytest.raises(SystemExit):
        main(
            [
                "detect",
                "tile",
                str(tmp_path / "a"),
                str(tmp_path / "b"),
                "--scale",
                "1,2,3",
                "--out",
                str(tmp_path / "u"),
            ]
        )
    assert "3 factors for 2 folders" in capsys.readouterr().err


def test_keep_empty_thins_the_tiles_without_berries_only(tmp_path):
    _square_dataset(tmp_path / "ds", np.random.default_rng(7))
    for split in ("train", "val"):  # a third frame with nothing on it: all its tiles are empty
        Image.fromarray(np.zeros((360, 640, 3), np.uint8)).save(tmp_path / f"ds/images/{split}/blank.png")
    full = tile_dataset([(tmp_path / "ds", 2.0)], tmp_path / "full")
    thin = tile_dataset([(tmp_path / "ds", 2.0)], tmp_path / "thin", keep_empty=0.0)
    assert thin.instances == full.instances  # every labelled tile kept
    labelled = lambda d: sum(1 for f in (d / "labels/train").iterdir() if f.read_text())  # noqa: E731
    assert (
        labelled(tmp_path / "thin")
        == labelled(tmp_path / "full")
        == len(list((tmp_path / "thin/labels/train").iterdir()))
    )
    assert full.tiles["train"] - thin.tiles["train"] >= 15  # the blank frame's tiles, at least, are gone
