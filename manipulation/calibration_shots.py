"""Folders of calibration shots: images and the robot pose of each (``shots.json`` with
``q_rad`` per image, or ``T_base_flange``), as `triangulang calibrate` records and reads them."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from manipulation.calibration import CalibrationError
from manipulation.kinematics import fk_flange

SHOTS_FILE = "shots.json"


def load_shots(folder: str | Path) -> tuple[list[np.ndarray], list[np.ndarray], dict]:
    """(RGB images, T_base_flange per image, the shots.json document) of a shots folder."""
    root = Path(folder)
    spec = root / SHOTS_FILE
    if not spec.is_file():
        raise CalibrationError(f"{root}: no {SHOTS_FILE} (robot poses of the shots)")
    doc = json.loads(spec.read_text())
    images = sorted(p for p in root.iterdir() if p.suffix.lower() in (".png", ".jpg"))
    if "q_rad" in doc:
        flanges = [fk_flange(np.asarray(q, float)) for q in doc["q_rad"]]
    elif "T_base_flange" in doc:
        flanges = [np.asarray(T, float) for T in doc["T_base_flange"]]
    else:
        raise CalibrationError(f"{spec}: needs 'q_rad' or 'T_base_flange'")
    if len(flanges) != len(images):
        raise CalibrationError(f"{root}: {len(images)} images but {len(flanges)} robot poses")
    rgb = []
    for p in images:
        bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if bgr is None:
            raise CalibrationError(f"cannot read image {p}")
        rgb.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    return rgb, flanges, doc


def save_shots(folder: str | Path, images: list[np.ndarray], q_rad: list[np.ndarray]) -> Path:
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    for i, img in enumerate(images):
        cv2.imwrite(str(root / f"shot_{i:03d}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    (root / SHOTS_FILE).write_text(json.dumps({"q_rad": [np.asarray(q).tolist() for q in q_rad]}))
    return root
