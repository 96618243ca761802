"""The capture type: N views of one scene, shared by every producer (sim, cameras, folders).

Conventions (used everywhere in the project):
- Camera frame is OpenCV's: x right, y down, z forward (looking direction).
- ``K`` is the 3x3 pinhole intrinsic matrix in pixels.
- ``T_world_cam`` (4x4) maps points from the camera frame to the world frame:
  ``p_world = T_world_cam @ [p_cam; 1]``. In the sim the world frame is the robot base frame.
- ``depth_m`` is the z-depth along the optical axis in metres (not ray length); 0 or NaN = invalid.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from perception.keep_out import Capsule, capsules_from_json, capsules_to_json


class CaptureError(ValueError):
    """A capture (or a capture folder) is malformed: the message names the view and the field."""


def _check_matrix(name: str, view: str, m: np.ndarray | None, shape: tuple[int, ...]) -> None:
    if m is None:
        return
    if m.shape != shape:
        raise CaptureError(f"view {view!r}: {name} has shape {m.shape}, expected {shape}")
    if not np.all(np.isfinite(m)):
        raise CaptureError(f"view {view!r}: {name} contains NaN or inf")


@dataclass(frozen=True)
class View:
    """One image with optional metric geometry.

    rgb: (H, W, 3) uint8.
    depth_m: (H, W) float32 z-depth [m] or None.
    K: (3, 3) intrinsics [px] or None.
    T_world_cam: (4, 4) world-from-camera (OpenCV camera frame) or None.
    keep_out: Capsules in the capture's frame where this view's pixels are not the scene
    (the robot's body when the view was taken: perception.keep_out).
    """

    name: str
    rgb: np.ndarray
    depth_m: np.ndarray | None = None
    K: np.ndarray | None = None
    T_world_cam: np.ndarray | None = None
    keep_out: tuple[Capsule, ...] = ()

    def __post_init__(self) -> None:
        if not self.name:
            raise CaptureError("a view needs a non-empty name")
        rgb = np.asarray(self.rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise CaptureError(
                f"view {self.name!r}: rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}"
            )
        if self.depth_m is not None:
            d = np.asarray(self.depth_m)
            if d.shape != rgb.shape[:2]:
                raise CaptureError(
                    f"view {self.name!r}: depth_m has shape {d.shape}, rgb is {rgb.shape[:2]}"
                )
        _check_matrix("K", self.name, None if self.K is None else np.asarray(self.K), (3, 3))
        T = None if self.T_world_cam is None else np.asarray(self.T_world_cam)
        _check_matrix("T_world_cam", self.name, T, (4, 4))
        if T is not None:
            R = T[:3, :3]
            if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
                raise CaptureError(f"view {self.name!r}: T_world_cam rotation is not orthonormal")
        if not all(isinstance(c, Capsule) for c in self.keep_out):
            raise CaptureError(f"view {self.name!r}: keep_out must hold perception Capsules")
        object.__setattr__(self, "keep_out", tuple(self.keep_out))

    @property
    def hw(self) -> tuple[int, int]:
        return int(self.rgb.shape[0]), int(self.rgb.shape[1])

    def resized(self, width: int, height: int) -> View:
        """The view at width x height [px]: colour area-averaged, depth nearest-neighbour (an
        average across an edge would invent depth), K scaled about pixel centres."""
        import cv2

        h, w = self.hw
        if (w, h) == (width, height):
            return self
        sx, sy = width / w, height / h
        rgb = cv2.resize(self.rgb, (width, height), interpolation=cv2.INTER_AREA)
        depth = None
        if self.depth_m is not None:
            depth = cv2.resize(np.asarray(self.depth_m, np.float32), (width, height),
                               interpolation=cv2.INTER_NEAREST)  # fmt: skip
        K = None
        if self.K is not None:
            K = np.asarray(self.K, float).copy()
            K[0, 0], K[0, 1], K[1, 1] = K[0, 0] * sx, K[0, 1] * sx, K[1, 1] * sy
            K[0, 2], K[1, 2] = (K[0, 2] + 0.5) * sx - 0.5, (K[1, 2] + 0.5) * sy - 0.5
        return View(self.name, rgb, depth, K, self.T_world_cam, self.keep_out)


@dataclass(frozen=True)
class Capture:
    """N views of one static scene. ``frame`` names the world frame poses are expressed in."""

    views: tuple[View, ...]
    frame: str = "world"
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.views) == 0:
            raise CaptureError("a capture needs at least one view")
        names = [v.name for v in self.views]
        if len(set(names)) != len(names):
            raise CaptureError(f"view names must be unique, got {names}")
        object.__setattr__(self, "views", tuple(self.views))

    def __len__(self) -> int:
        return len(self.views)

    def __iter__(self) -> Iterator[View]:
        return iter(self.views)

    def content_key(self) -> str:
        """A digest of every view's name, pixels, depth and calibration: equal captures (the
        same content, not the same object) share it, so per-capture work can be cached."""
        import hashlib

        h = hashlib.blake2b(digest_size=16)
        for v in self.views:
            h.update(v.name.encode())
            h.update(np.ascontiguousarray(v.rgb).tobytes())
            if v.depth_m is not None:
                h.update(np.ascontiguousarray(v.depth_m).tobytes())
            for m in (v.K, v.T_world_cam):
                if m is not None:
                    h.update(np.ascontiguousarray(m, dtype=np.float64).tobytes())
            if v.keep_out:
                h.update(repr(v.keep_out).encode())
        return h.hexdigest()

    def __getitem__(self, i: int) -> View:
        return self.views[i]

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.views]

    @property
    def has_depth(self) -> bool:
        return all(v.depth_m is not None for v in self.views)

    @property
    def has_intrinsics(self) -> bool:
        return all(v.K is not None for v in self.views)

    @property
    def has_poses(self) -> bool:
        return all(v.T_world_cam is not None for v in self.views)

    def fit(self, max_side_px: int) -> Capture:
        """Views downscaled (aspect kept) so their longer side is at most max_side_px; views
        already that small stay as they are."""
        views = []
        for v in self.views:
            h, w = v.hw
            s = min(1.0, max_side_px / max(h, w))
            views.append(v.resized(max(1, round(w * s)), max(1, round(h * s))))
        return Capture(tuple(views), self.frame, dict(self.meta))

    def select(self, names: Sequence[str]) -> Capture:
        by_name = {v.name: v for v in self.views}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise CaptureError(f"unknown view(s) {missing}; capture has {self.names}")
        return Capture(tuple(by_name[n] for n in names), self.frame, dict(self.meta))

    # ---- folder format -------------------------------------------------------------------
    # DIR/cameras.json  {"frame": ..., "views": [{"name", "image", "depth"?, "depth_unit_m"?,
    #                    "K"?, "T_world_cam"?, "keep_out"?}], "meta": {...}}
    # DIR/<name>.png    RGB image;  depth (optional): DIR/<name>_depth.npy float32 [m], or
    # DIR/<name>_depth.png 16-bit counts of depth_unit_m (default 1 mm; 0 = invalid)

    def save(self, out_dir: str | Path, depth_format: str = "npy") -> Path:
        """Write the folder format above; depth_format: 'npy' (float32 metres, exact) or
        'png16' (16-bit millimetres: what a RealSense reports, 0 = invalid, beyond 65.5 m
        saturates)."""
        import cv2

        if depth_format not in DEPTH_FORMATS:
            raise CaptureError(f"depth format {depth_format!r}; choose from {DEPTH_FORMATS}")
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        entries = []
        for v in self.views:
            entry: dict = {"name": v.name, "image": f"{v.name}.png"}
            cv2.imwrite(str(out / entry["image"]), cv2.cvtColor(v.rgb, cv2.COLOR_RGB2BGR))
            if v.depth_m is not None and depth_format == "png16":
                entry["depth"], entry["depth_unit_m"] = f"{v.name}_depth.png", PNG16_UNIT_M
                d = np.nan_to_num(np.asarray(v.depth_m, float), nan=0.0) / PNG16_UNIT_M
                counts = np.clip(np.round(d), 0, 65535).astype(np.uint16)
                cv2.imwrite(str(out / entry["depth"]), counts)
            elif v.depth_m is not None:
                entry["depth"] = f"{v.name}_depth.npy"
                np.save(out / entry["depth"], np.asarray(v.depth_m, dtype=np.float32))
            if v.K is not None:
                entry["K"] = np.asarray(v.K).tolist()
            if v.T_world_cam is not None:
                entry["T_world_cam"] = np.asarray(v.T_world_cam).tolist()
            if v.keep_out:
                entry["keep_out"] = capsules_to_json(v.keep_out)
            entries.append(entry)
        doc = {"frame": self.frame, "views": entries, "meta": self.meta}
        (out / "cameras.json").write_text(json.dumps(doc, indent=1))
        return out

    @classmethod
    def load(cls, in_dir: str | Path) -> Capture:
        """Load a capture folder: cameras.json if present, else every *.png/*.jpg as a view."""
        import cv2

        root = Path(in_dir)
        if not root.is_dir():
            raise CaptureError(f"capture folder {root} does not exist")
        spec = root / "cameras.json"
        if spec.exists():
            try:
                doc = json.loads(spec.read_text())
                entries = doc["views"]
            except (json.JSONDecodeError, KeyError, TypeError) as e:
                raise CaptureError(f"{spec}: not a valid cameras file ({e})") from e
            frame = doc.get("frame", "world")
            meta = doc.get("meta", {})
        else:  # images, each with its <name>_depth.npy / _depth.png when present
            imgs = sorted(p for p in root.iterdir() if p.suffix.lower() in {".png", ".jpg"})
            entries = []
            for p in (p for p in imgs if not p.stem.endswith("_depth")):
                entry = {"name": p.stem, "image": p.name}
                for ext in (".npy", ".png"):
                    if (root / f"{p.stem}_depth{ext}").exists():
                        entry["depth"] = f"{p.stem}_depth{ext}"
                        break
                entries.append(entry)
            frame, meta = "world", {}
        views = []
        for e in entries:
            name = e.get("name")
            img_path = root / str(e.get("image", ""))
            bgr = cv2.imread(str(img_path), cv2.IMREAD_COLOR)
            if bgr is None:
                raise CaptureError(f"{spec}: view {name!r}: cannot read image {img_path}")
            depth = None
            if e.get("depth"):
                dpath = root / e["depth"]
                if not dpath.exists():
                    raise CaptureError(f"{spec}: view {name!r}: depth file {dpath} missing")
                depth = _read_depth(dpath, float(e.get("depth_unit_m", PNG16_UNIT_M)))
                if depth is None or depth.shape != bgr.shape[:2]:
                    raise CaptureError(
                        f"{spec}: view {name!r}: depth {dpath.name} is not a depth image of the "
                        f"view's size {bgr.shape[1]}x{bgr.shape[0]}"
                    )
            K = np.array(e["K"], dtype=np.float64) if e.get("K") is not None else None
            T = np.array(e["T_world_cam"], dtype=np.float64) if e.get("T_world_cam") else None
            try:
                keep_out = capsules_from_json(e.get("keep_out", ()))
            except ValueError as err:
                raise CaptureError(f"{spec}: view {name!r}: {err}") from err
            views.append(
                View(str(name), cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), depth, K, T, keep_out)
            )
        if not views:
            raise CaptureError(f"capture folder {root} holds no images")
        return cls(tuple(views), frame, meta)


DEPTH_FORMATS = ("npy", "png16")
PNG16_UNIT_M = 0.001  # a 16-bit depth PNG counts millimetres unless cameras.json says otherwise


def _read_depth(path: Path, unit_m: float) -> np.ndarray | None:
    """(H, W) float32 z-depth [m] from a .npy (metres) or a 16-bit PNG (counts of unit_m),
    0 = invalid; None if the file is neither."""
    import cv2

    if path.suffix.lower() == ".npy":
        try:
            d = np.load(path)
        except (OSError, ValueError):
            return None
        return d.astype(np.float32) if d.ndim == 2 else None
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.ndim != 2 or raw.dtype != np.uint16:
        return None
    return raw.astype(np.float32) * np.float32(unit_m)
