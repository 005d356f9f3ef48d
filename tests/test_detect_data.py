"""`clasp detect import|augment` on small hand-made Roboflow exports (both formats): three
classes, an EXIF-rotated image, a corrupt label line, a corrupt image."""

import json
import zipfile

import numpy as np
import pytest
import yaml
from PIL import Image

from clasp_cli.cli import main
from clasp_cli.data.augment import NOISE_FRACTION, pipeline
from clasp_cli.data.dataset_import import import_dataset
from clasp_cli.errors import InputError

NAMES = ["immature", "mature", "semi-mature"]  # Roboflow's order is alphabetical, not ours


def _image(path, w, h, exif_orientation=None):
    im = Image.fromarray(np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8))
    if exif_orientation:
        exif = Image.Exif()
        exif[0x0112] = exif_orientation
        im.save(path, exif=exif)
    else:
        im.save(path)


@pytest.fixture
def yolo_export(tmp_path):
    root = tmp_path / "yolo"
    for split in ("train", "valid", "test"):
        (root / split / "images").mkdir(parents=True)
        (root / split / "labels").mkdir(parents=True)
    (root / "data.yaml").write_text(yaml.safe_dump({"names": NAMES, "nc": 3}))
    _image(root / "train/images/a.jpg", 2000, 1000)  # shrinks to 1280 x 640
    (root / "train/labels/a.txt").write_text(
        "0 0.1 0.1 0.3 0.1 0.3 0.4 0.1 0.4\n"  # a polygon: box x 0.1-0.3, y 0.1-0.4
        "1 0.5 0.5 0.2 0.2\n"  # a detection line: cx cy w h
        "2 0.6 0.6 0.7 0.6 0.7 0.8\n"  # semi-mature: becomes immature
        "1 0.2 0.2 oops 0.3 0.3 0.3\n"
    )  # corrupt
    _image(root / "valid/images/b.jpg", 40, 20, exif_orientation=6)  # stored 40 x 20, shown 20 x 40
    (root / "valid/labels/b.txt").write_text("1 0.25 0.25 0.75 0.25 0.75 0.75 0.25 0.75\n")
    (root / "test/images/c.jpg").write_bytes(b"\xff\xd8 not a jpeg")
    (root / "test/labels/c.txt").write_text("")
    return root


def test_yolo_export_to_dataset(yolo_export, tmp_path):
    out = tmp_path / "ds"
    rep = import_dataset(yolo_export, out)
    assert dict(rep.images) == {"train": 1, "val": 1}
    assert rep.instances == {"immature": 2, "mature": 2} and rep.merged == {"semi-mature": 1}
    assert any("a.txt:4" in p and "cannot parse" in p for p in rep.problems)  # file and line
    assert any("c.jpg" in p and "not a readable image" in p for p in rep.problems)
    with Image.open(out / "images/train/a.jpg") as im:
        assert im.size == (1280, 640)
    with Image.open(out / "images/val/b.jpg") as im:
        assert im.size == (20, 40)  # turned upright by EXIF
    rows = [list(map(float, line.split())) for line in (out / "labels/train/a.txt").read_text().splitlines()]
    assert rows[0] == pytest.approx([0, 0.2, 0.25, 0.2, 0.3])
    assert rows[1] == pytest.approx([1, 0.5, 0.5, 0.2, 0.2])
    assert rows[2] == pytest.approx([0, 0.65, 0.7, 0.1, 0.2])
    doc = yaml.safe_load((out / "data.yaml").read_text())
    assert doc["names"] == {0: "immature", 1: "mature"} and doc["train"] == "images/train"
    assert json.loads((out / "import_report.json").read_text())["merged"] == {"semi-mature": 1}


def test_strict_import_fails_and_writes_nothing(yolo_export, tmp_path):
    out = tmp_path / "ds"
    with pytest.raises(InputError, match="strict"):
        import_dataset(yolo_export, out, strict=True)
    assert not out.exists() and not any(p.name.startswith(".ds") for p in tmp_path.iterdir())


def test_coco_export_in_a_zip_with_new_splits(tmp_path):
    folder = tmp_path / "coco" / "train"
    folder.mkdir(parents=True)
    for k in range(10):
        _image(folder / f"im{k}.jpg", 100, 50)
    doc = {
        "images": [{"id": k, "file_name": f"im{k}.jpg", "width": 100, "height": 50} for k in range(10)],
        "categories": [
            {"id": 0, "name": "berries", "supercategory": "none"},
            {"id": 1, "name": "Immature"},
            {"id": 2, "name": "Mature"},
            {"id": 3, "name": "semi_mature"},
        ],
        "annotations": [
            {
                "id": 0,
                "image_id": 0,
                "category_id": 2,
                "bbox": [10, 5, 20, 10],
                "segmentation": [[10, 5, 30, 5, 30, 15, 10, 15]],
            },
            {"id": 1, "image_id": 1, "category_id": 3, "bbox": [0, 0, 50, 25], "segmentation": []},
            {"id": 2, "image_id": 2, "category_id": 9, "bbox": [0, 0, 5, 5]},
        ],
    }
    (folder / "_annotations.coco.json").write_text(json.dumps(doc))
    zpath = tmp_path / "export.zip"
    with zipfile.ZipFile(zpath, "w") as z:
        for p in (tmp_path / "coco").rglob("*"):
            z.write(p, p.relative_to(tmp_path / "coco"))
    out = tmp_path / "ds"
    rep = import_dataset(zpath, out, split=(0.7, 0.2, 0.1), seed=1)
    assert dict(rep.images) == {"train": 7, "val": 2, "test": 1}
    assert rep.instances == {"mature": 1, "immature": 1} and rep.merged == {"semi-mature": 1}
    assert any("category 9" in p for p in rep.problems)
    label = next(p for p in out.rglob("im0.txt"))
    assert list(map(float, label.read_text().split())) == pytest.approx([1, 0.2, 0.2, 0.2, 0.2])
    assert rep.images == import_dataset(zpath, tmp_path / "again", split=(0.7, 0.2, 0.1), seed=1).images


def test_augmentation_statistics():
    """Exposure within +/-9% (times a 5% channel gain), salt and pepper on at most 1.09% of pixels."""
    img = np.full((200, 300, 3), 120, np.uint8)
    aug = pipeline(seed=3)
    ratios, noisy = [], []
    for _ in range(300):
        out = aug(image=img)["image"].astype(float)
        scale = np.median(out.reshape(-1, 3), axis=0) / 120  # the exposure times each channel's gain
        ratios.append(scale)
        off = np.abs(out - scale * 120).max(axis=2) > 2  # pixels the noise set to 0 or 255
        noisy.append(off.mean())
    ratios, noisy = np.array(ratios), np.array(noisy)
    assert ratios.min() >= 0.91 * 0.95 - 0.01 and ratios.max() <= 1.09 * 1.05 + 0.01
    assert ratios.max() > 1.09 and ratios.min() < 0.91  # the range is used, not just its middle
    assert noisy.max() <= NOISE_FRACTION + 1e-3 and noisy.max() > NOISE_FRACTION / 2 and noisy.min() < 0.002


def test_augment_command_doubles_the_train_split_only(yolo_export, tmp_path, capsys):
    out = tmp_path / "ds"
    import_dataset(yolo_export, out)
    main(["detect", "augment", str(out), "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert rep == {"originals": 1, "written": 1, "problems": []}
    assert sorted(p.name for p in (out / "images/train").iterdir()) == ["a.jpg", "a_aug1.jpg"]
    assert (out / "labels/train/a_aug1.txt").read_text() == (out / "labels/train/a.txt").read_text()
    assert len(list((out / "images/val").iterdir())) == 1
    with pytest.raises(SystemExit):  # one clear line, not a second round of variants
        main(["detect", "augment", str(out)])
    assert "already augmented" in capsys.readouterr().err


@pytest.mark.parametrize("escape", ["absolute", "parent"])
def test_a_coco_file_name_outside_the_export_is_rejected_and_reported(tmp_path, escape):
    """An absolute or ../ file_name pulled any image on the machine into the dataset."""
    secret = tmp_path / "elsewhere" / "private.jpg"
    secret.parent.mkdir()
    _image(secret, 100, 50)
    folder = tmp_path / "coco" / "train"
    folder.mkdir(parents=True)
    _image(folder / "im0.jpg", 100, 50)
    outside = str(secret) if escape == "absolute" else "../../elsewhere/private.jpg"
    doc = {
        "images": [
            {"id": 0, "file_name": "im0.jpg", "width": 100, "height": 50},
            {"id": 1, "file_name": outside, "width": 100, "height": 50},
        ],
        "categories": [{"id": 2, "name": "Mature"}],
        "annotations": [{"id": k, "image_id": k, "category_id": 2, "bbox": [10, 5, 20, 10]} for k in (0, 1)],
    }
    (folder / "_annotations.coco.json").write_text(json.dumps(doc))
    rep = import_dataset(tmp_path / "coco", tmp_path / "ds", split=(1.0, 0.0, 0.0), seed=1)
    assert sum(rep.images.values()) == 1
    assert any("lies outside the export" in p and "private.jpg" in p for p in rep.problems)
    assert not list((tmp_path / "ds").rglob("private*"))


def _yolo_export(root, names="[immature, mature]"):
    (root / "train" / "images").mkdir(parents=True)
    (root / "train" / "labels").mkdir(parents=True)
    _image(root / "train" / "images" / "a.jpg", 100, 50)
    (root / "train" / "labels" / "a.txt").write_text("1 0.5 0.5 0.2 0.2\n")
    (root / "data.yaml").write_text(f"names: {names}\n")


@pytest.mark.parametrize(
    "damage, expected",
    [
        ("crc", "a damaged zip file"),  # a BadZipFile traceback before
        ("yaml", "not valid YAML"),  # a malformed data.yaml
        ("names", "'names' keys must be class ids"),  # non-integer names keys
        ("binary", "not UTF-8 text"),
    ],
)
def test_a_damaged_export_is_one_clear_error(tmp_path, damage, expected):
    from clasp_cli.errors import ClaspError

    src = tmp_path / "export"
    _yolo_export(src, names="{a: immature, b: mature}" if damage == "names" else "[immature, mature]")
    if damage == "yaml":
        (src / "data.yaml").write_text("names: [immature, mature\n")
    if damage == "binary":
        (src / "data.yaml").write_bytes(b"\xff\xfenames")
    if damage == "crc":
        zpath = tmp_path / "export.zip"
        with zipfile.ZipFile(zpath, "w", zipfile.ZIP_STORED) as z:
            z.writestr("data.yaml", "names: [immature, mature]\n" + "#" * 200)
        raw = bytearray(zpath.read_bytes())
        raw[raw.index(b"#" * 50) + 10] ^= 0xFF  # one byte of the member changed
        zpath.write_bytes(bytes(raw))
        src = zpath
    with pytest.raises(ClaspError, match=expected):
        import_dataset(src, tmp_path / "ds", split=(1.0, 0.0, 0.0))


def test_a_coco_image_of_no_size_is_reported_not_divided_by(tmp_path):
    folder = tmp_path / "coco" / "train"
    folder.mkdir(parents=True)
    for k in range(2):
        _image(folder / f"im{k}.jpg", 100, 50)
    doc = {
        "images": [
            {"id": 0, "file_name": "im0.jpg", "width": 100, "height": 50},
            {"id": 1, "file_name": "im1.jpg", "width": 0, "height": 50},
        ],
        "categories": [{"id": 2, "name": "Mature"}],
        "annotations": [{"id": k, "image_id": k, "category_id": 2, "bbox": [10, 5, 20, 10]} for k in (0, 1)],
    }
    (folder / "_annotations.coco.json").write_text(json.dumps(doc))
    rep = import_dataset(tmp_path / "coco", tmp_path / "ds", split=(1.0, 0.0, 0.0))
    assert any("0 x 50 pixels" in p for p in rep.problems) and rep.instances["mature"] == 1


def test_the_report_counts_what_the_dataset_holds(tmp_path):
    """An unreadable image's boxes and a label with a negative width were counted as
    instances (mature 5 where the written labels held 2), and the negative box was flipped."""
    src = tmp_path / "export"
    _yolo_export(src)
    labels = src / "train" / "labels"
    (labels / "a.txt").write_text("1 0.5 0.5 0.2 0.2\n1 0.3 0.3 0.1 0.1\n1 0.7 0.7 -0.2 0.2\n")
    (src / "train" / "images" / "broken.jpg").write_bytes(b"\xff\xd8 not a jpeg")
    (labels / "broken.txt").write_text("1 0.5 0.5 0.2 0.2\n1 0.4 0.4 0.2 0.2\n0 0.5 0.5 0.1 0.1\n")
    out = tmp_path / "ds"
    rep = import_dataset(src, out, split=(1.0, 0.0, 0.0))
    written = [ln for f in (out / "labels").rglob("*.txt") for ln in f.read_text().splitlines()]
    assert len(written) == 2 and rep.instances == {"mature": 2}
    assert any("a.txt:3" in p and "must be above 0" in p for p in rep.problems)
    assert any("broken.jpg: not a readable image" in p for p in rep.problems)
