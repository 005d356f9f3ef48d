"""A ChArUco board in the simulated scene, for hand-eye calibration: on a stand in front of
the robot (eye-in-hand) or on a plate fixed to the gripper (eye-to-hand).

The board is a thin plate mesh whose front face carries the printed board as a texture,
mapped edge to edge, so that the rendered chessboard corners are where the board frame
puts them (calib/board.py makes the image and defines the frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.etree import ElementTree as ET

import cv2
import numpy as np

from .mjcf import fmt, quat_wxyz

TEXTURE_FILE = "charuco_board.png"
PLATE_THICKNESS_M = 0.004


@dataclass(frozen=True)
class BoardPlacement:
    image: np.ndarray  # the printed board, grey uint8, its white margin included
    extent_m: tuple[float, float, float, float]  # x0, y0, x1, y1: the image's edges in the board frame
    parent: str  # "world" (the stand) or "tool" (on the gripper)
    T_parent_board: np.ndarray  # (4, 4) board frame in the base frame or in the tool frame


def texture_png(placement: BoardPlacement) -> bytes:
    ok, png = cv2.imencode(".png", placement.image)
    if not ok:
        raise ValueError("the board image could not be encoded")
    return png.tobytes()


def add_board(root: ET.Element, placement: BoardPlacement) -> None:
    """The board's texture, material, mesh and body into a scene's MJCF (after the arm)."""
    x0, y0, x1, y1 = placement.extent_m
    t = PLATE_THICKNESS_M
    # the front face at z = 0 faces -z (a viewer facing the board); the plate extends behind it
    verts = np.array(
        [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0), (x0, y0, t), (x1, y0, t), (x1, y1, t), (x0, y1, t)]
    )
    texcoord = np.column_stack([(verts[:, 0] - x0) / (x1 - x0), (verts[:, 1] - y0) / (y1 - y0)])
    faces = [
        (0, 2, 1),
        (0, 3, 2),
        (4, 5, 6),
        (4, 6, 7),
        (0, 1, 5),
        (0, 5, 4),
        (1, 2, 6),
        (1, 6, 5),
        (2, 3, 7),
        (2, 7, 6),
        (3, 0, 4),
        (3, 4, 7),
    ]
    asset = root.find("asset")
    ET.SubElement(asset, "texture", name="charuco", type="2d", file=TEXTURE_FILE)
    ET.SubElement(asset, "material", name="charuco", texture="charuco", emission="0.5", specular="0.05")
    ET.SubElement(asset, "mesh", name="charuco", vertex=fmt(verts), texcoord=fmt(texcoord), face=fmt(np.array(faces)))
    if placement.parent == "world":
        parent = root.find("worldbody")
    else:
        parent = next(body for body in root.iter("body") if body.get("name") == "tool")
    T = placement.T_parent_board
    body = ET.SubElement(parent, "body", name="charuco_board", pos=fmt(T[:3, 3]), quat=fmt(quat_wxyz(T[:3, :3])))
    ET.SubElement(
        body,
        "geom",
        name="charuco_board",
        type="mesh",
        mesh="charuco",
        material="charuco",
        mass="0.05",
        contype="0",
        conaffinity="0",
    )
    if placement.parent == "world":  # the stand's post, down to the ground behind the plate
        ET.SubElement(
            body,
            "geom",
            name="charuco_stand",
            type="cylinder",
            size="0.012",
            fromto=fmt([(x0 + x1) / 2, y1, t, (x0 + x1) / 2, y1 + 1.2, t]),
            rgba="0.3 0.3 0.32 1",
            contype="0",
            conaffinity="0",
        )
