"""`clasp detect augment`: SPEC 4's offline augmentation, on the train split only. Each train
image gains `copies` photometric variants (the boxes do not move):
- exposure +/-9%: the whole image times one factor in [0.91, 1.09];
- camera-gain variation 0.05: each colour channel times its own factor in [0.95, 1.05];
- noise on up to 1.09% of the pixels: salt and pepper (albumentations' `amount`, a fraction of
  pixels; its current docs' `amount_range` is ignored by 2.0.8).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from ..errors import InputError

EXPOSURE = 0.09
GAIN = 0.05
NOISE_FRACTION = 0.0109
SUFFIX = "_aug"


def pipeline(seed: int):
    import albumentations as A

    return A.Compose(
        [
            A.MultiplicativeNoise(multiplier=(1 - EXPOSURE, 1 + EXPOSURE), per_channel=False, elementwise=False, p=1.0),
            A.MultiplicativeNoise(multiplier=(1 - GAIN, 1 + GAIN), per_channel=True, elementwise=False, p=1.0),
            A.SaltAndPepper(amount=(0.0, NOISE_FRACTION), p=1.0),
        ],
        seed=seed,
    )


@dataclass
class AugmentReport:
    originals: int
    written: int
    problems: list[str]


def augment_dataset(folder: Path, copies: int = 1, seed: int = 0) -> AugmentReport:
    folder = Path(folder)
    images, labels = folder / "images" / "train", folder / "labels" / "train"
    if not images.is_dir():
        raise InputError(f"{folder}: no images/train (a `clasp detect import` dataset)")
    if copies < 1:
        raise InputError("--copies must be 1 or more")
    originals = sorted(p for p in images.iterdir() if SUFFIX not in p.stem and p.suffix.lower() in (".jpg", ".png"))
    if any(SUFFIX in p.stem for p in images.iterdir()):
        raise InputError(f"{images}: already augmented (images named *{SUFFIX}*); import again to start over")
    aug = pipeline(seed)
    written, problems = 0, []
    for img in originals:
        try:
            with Image.open(img) as im:
                rgb = np.asarray(im.convert("RGB"))
        except Exception as exc:  # a decoder's any failure (Ultralytics' HEIF hook turns some into ImportError)
            problems.append(f"{img}: not a readable image ({type(exc).__name__}); not augmented")
            continue
        label = labels / f"{img.stem}.txt"
        for k in range(1, copies + 1):
            stem = f"{img.stem}{SUFFIX}{k}"
            Image.fromarray(aug(image=rgb)["image"]).save(images / f"{stem}.jpg", quality=95)
            if label.is_file():
                shutil.copyfile(label, labels / f"{stem}.txt")
            else:
                (labels / f"{stem}.txt").write_text("")
            written += 1
    return AugmentReport(len(originals), written, problems)
