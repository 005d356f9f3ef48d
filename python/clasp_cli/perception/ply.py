"""Point clouds as ASCII PLY, for inspection in MeshLab, CloudCompare or Open3D."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError


def write_ply(path: Path, points: np.ndarray) -> None:
    p = np.asarray(points, float).reshape(-1, 3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = [
        "ply",
        "format ascii 1.0",
        f"element vertex {len(p)}",
        "property float x",
        "property float y",
        "property float z",
        "end_header",
    ]
    body = "\n".join(f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in p)
    path.write_text("\n".join(header) + "\n" + (body + "\n" if len(p) else ""))


def read_ply(path: Path) -> np.ndarray:
    """The vertices of an ASCII PLY with x, y, z first."""
    lines = Path(path).read_text().splitlines()
    try:
        end = lines.index("end_header")
        n = next(int(line.split()[2]) for line in lines[:end] if line.startswith("element vertex"))
        return np.array([[float(v) for v in line.split()[:3]] for line in lines[end + 1 : end + 1 + n]]).reshape(-1, 3)
    except (ValueError, StopIteration, IndexError) as exc:
        raise InputError(f"{path}: not an ASCII PLY point cloud ({exc})") from None
