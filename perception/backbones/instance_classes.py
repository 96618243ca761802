"""What one masked object in one view is: a small classifier over the backbone's trained
classes (and "other"), for the Localizer's class competition.

The sim backbone answers one text phrase per pixel; at 128 px an object covers 60-200
pixels and its class is read from the average of each class word's pixel map over them
(perception/competition.py), which confuses lookalikes (a toy car read as a box, a pear as an
apple). A crop of the whole object, its mask and its depth profile, with the crop's metric
size, is a different and easier question: one label per object view. The classifier is the
sim stand-in's: an open-vocabulary backbone (SAM3) keeps the class maps.

Crops: ``instance_crop`` (one view, one mask) -> (CROP_CHANNELS, CROP_PX, CROP_PX) float32
plus the crop's side [m]; the network: ``InstanceClassNet``; loading and running it:
``InstanceClassifier`` (``load_instance_classifier``).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import torch
from torch import nn

CROP_PX = 24
CROP_CHANNELS = 5  # RGB, mask, depth relative to the object's median [0.05 m units]
CROP_PAD = 0.35  # context around the mask's box, a fraction of its longer side
DEPTH_UNIT_M = 0.05
OTHER = "other"  # every object that is none of the trained classes


class Crop(NamedTuple):
    """image: (CROP_CHANNELS, CROP_PX, CROP_PX) float32; side_m: the crop's side at the
    object's median depth [m] (0 when the mask has no valid depth)."""

    image: np.ndarray
    side_m: float


def instance_crop(
    rgb: np.ndarray, depth_m: np.ndarray | None, mask: np.ndarray, fx_px: float
) -> Crop | None:
    """rgb (H, W, 3) uint8; depth_m (H, W) [m], NaN or 0 where invalid (or None); mask (H, W)
    bool; fx_px: the view's focal length [px] -> the object's square crop (None for an empty
    mask). Pixels outside the image read as zero."""
    rows, cols = np.nonzero(mask)
    if rows.size == 0:
        return None
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    side = max(r1 - r0, c1 - c0)
    side = int(np.ceil(side * (1 + 2 * CROP_PAD))) + 2
    rc, cc = (r0 + r1) / 2, (c0 + c1) / 2
    top, left = int(round(rc - side / 2)), int(round(cc - side / 2))
    H, W = mask.shape
    depth = np.zeros((H, W), np.float32) if depth_m is None else np.nan_to_num(depth_m, nan=0.0)
    stack = np.concatenate(
        [rgb.astype(np.float32) / 255.0 - 0.5, mask[..., None].astype(np.float32),
         depth[..., None].astype(np.float32)], axis=-1,
    )  # fmt: skip
    out = np.zeros((side, side, CROP_CHANNELS), np.float32)
    sr0, sc0 = max(top, 0), max(left, 0)
    sr1, sc1 = min(top + side, H), min(left + side, W)
    out[sr0 - top : sr1 - top, sc0 - left : sc1 - left] = stack[sr0:sr1, sc0:sc1]
    d_obj = depth[mask]
    d_obj = d_obj[d_obj > 0]
    med = float(np.median(d_obj)) if d_obj.size else 0.0
    d = out[..., 4]
    rel = np.where(d > 0, np.clip((d - med) / DEPTH_UNIT_M, -2.0, 2.0), 0.0) if med else 0.0 * d
    out[..., 4] = rel
    interp = cv2.INTER_AREA if side > CROP_PX else cv2.INTER_LINEAR
    img = np.stack([cv2.resize(np.ascontiguousarray(out[..., c]), (CROP_PX, CROP_PX),
                               interpolation=interp) for c in range(CROP_CHANNELS)])  # fmt: skip
    side_m = side * med / fx_px if med > 0 and fx_px > 0 else 0.0
    return Crop(img, side_m)


def _block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(True),
        nn.MaxPool2d(2),
    )  # fmt: skip


class InstanceClassNet(nn.Module):
    """crops (B, CROP_CHANNELS, CROP_PX, CROP_PX), side_m (B,) [m] -> logits (B, n_classes +
    n_colours): the class's, then the colour's (a second head on the same features)."""

    def __init__(self, n_classes: int, width: int = 32, n_colours: int = 0):
        super().__init__()
        self.width, self.n_classes, self.n_colours = width, n_classes, n_colours
        self.features = nn.Sequential(
            _block(CROP_CHANNELS, width), _block(width, 2 * width), _block(2 * width, 4 * width)
        )
        self.head = nn.Sequential(
            nn.Linear(4 * width + 1, 2 * width),
            nn.ReLU(True),
            nn.Linear(2 * width, n_classes + n_colours),
        )

    def forward(self, crops: torch.Tensor, side_m: torch.Tensor) -> torch.Tensor:
        f = self.features(crops).mean(dim=(2, 3))
        size = torch.log(side_m.clamp(min=0.01) / 0.1)[:, None]  # 0 for a 10 cm crop
        return self.head(torch.cat([f, size], dim=1))


class InstanceClassifier:
    """A trained InstanceClassNet, its class names (the last is OTHER) and colour names (none
    for a net without the colour head)."""

    def __init__(self, net: InstanceClassNet, classes: tuple[str, ...], colours=()):
        self.net = net.eval()
        self.classes = tuple(classes)
        self.colours = tuple(colours)

    def predict(self, crops: list[Crop]) -> tuple[np.ndarray, np.ndarray]:
        """crops -> class probabilities (K, n_classes) and colour probabilities (K,
        n_colours), each row summing to 1."""
        nc, nk = len(self.classes), len(self.colours)
        if not crops:
            return np.zeros((0, nc), np.float32), np.zeros((0, nk), np.float32)
        x = torch.from_numpy(np.stack([c.image for c in crops]))
        s = torch.tensor([c.side_m for c in crops], dtype=torch.float32)
        with torch.inference_mode():
            logits = self.net(x, s)
            cls = torch.softmax(logits[:, :nc], dim=1).numpy()
            col = torch.softmax(logits[:, nc : nc + nk], dim=1).numpy() if nk else None
        return cls, (np.zeros((len(crops), 0), np.float32) if col is None else col)

    def probs(self, crops: list[Crop]) -> np.ndarray:
        """crops -> (K, n_classes) class probabilities (rows sum to 1)."""
        return self.predict(crops)[0]


def save_instance_classifier(
    path: str | Path, net: InstanceClassNet, classes, colours=(), meta=None
) -> None:
    """Writes {"classes", "colours", "width", "state_dict" (float16), "meta"} to path."""
    if len(classes) != net.n_classes or len(colours) != net.n_colours:
        raise ValueError("instance classifier: the names disagree with the network's heads")
    sd = {k: (v.half() if v.is_floating_point() else v) for k, v in net.state_dict().items()}
    torch.save({"classes": list(classes), "colours": list(colours), "width": net.width,
                "state_dict": sd, "meta": dict(meta or {})}, path)  # fmt: skip


def load_instance_classifier(path: str | Path) -> InstanceClassifier:
    """The classifier saved by ``save_instance_classifier`` (weights cast back to float32)."""
    ck = torch.load(path, map_location="cpu", weights_only=True)
    classes = tuple(ck["classes"])
    if not classes or classes[-1] != OTHER:
        raise ValueError(f"{path}: an instance classifier's last class must be {OTHER!r}")
    colours = tuple(ck.get("colours", ()))
    net = InstanceClassNet(len(classes), int(ck["width"]), len(colours))
    net.load_state_dict({k: v.float() if v.is_floating_point() else v
                         for k, v in ck["state_dict"].items()})  # fmt: skip
    return InstanceClassifier(net, classes, colours)
