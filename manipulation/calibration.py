"""The hand-eye calibration file (``HandEyeCalibration``, JSON) and the image-to-file solve.

The file is what the robot pipeline reads to map perception's frame into the robot base frame:
``mode`` "eye_in_hand" holds ``T_flange_cam`` (a wrist camera), "eye_to_hand" ``T_base_cam``
(a fixed camera), plus the intrinsics used (top-level ``K``, ``dist``, ``image_size``, so
``perception.cameras.load_intrinsics`` reads the same file), the board, and the residual
diagnostics of every method tried. The solver itself is ``manipulation.hand_eye``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from manipulation.charuco import (
    BoardNotFoundError,
    CalibrationError,
    CharucoBoardSpec,
    detect_board,
    estimate_board_pose,
)
from manipulation.hand_eye import (
    METHODS,
    MODES,
    DegenerateMotionError,
    HandEyeSolution,
    Residuals,
    TooFewViewsError,
    as_transform,
    solve_hand_eye,
)

FILE_FORMAT = "triangulang.hand_eye/1"
__all__ = [
    "FILE_FORMAT",
    "METHODS",
    "MODES",
    "CalibrationError",
    "DegenerateMotionError",
    "HandEyeCalibration",
    "Residuals",
    "TooFewViewsError",
    "calibrate_from_images",
    "calibration_from_solution",
    "solve_hand_eye",
]


def _nan_to_none(x):
    """NaN is not JSON: write null (from_json reads it back as nan)."""
    if isinstance(x, dict):
        return {k: _nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_nan_to_none(v) for v in x]
    if isinstance(x, float) and x != x:
        return None
    return x


def _T_or_none(v) -> np.ndarray | None:
    return None if v is None else np.asarray(v, dtype=np.float64)


@dataclass(frozen=True)
class HandEyeCalibration:
    """A camera's calibration, as saved in the file the robot pipeline reads.

    mode: "eye_in_hand" (``T_flange_cam`` set) or "eye_to_hand" (``T_base_cam`` set);
    camera: the camera's name (the capture view name it applies to);
    T_board: the board in the fixed frame (T_base_board / T_flange_board), a by-product;
    method, n_views, residuals: how it was solved; per_method: {method: Residuals};
    K (3, 3), dist (5,), image_size (W, H): the intrinsics used (optional);
    board: the board used (optional); meta: free-form (dates, robot serial, notes).
    """

    mode: str
    camera: str
    T_flange_cam: np.ndarray | None = None
    T_base_cam: np.ndarray | None = None
    T_board: np.ndarray | None = None
    method: str = "manual"
    n_views: int = 0
    residuals: Residuals | None = None
    per_method: dict = field(default_factory=dict)
    K: np.ndarray | None = None
    dist: np.ndarray | None = None
    image_size: tuple[int, int] | None = None
    board: CharucoBoardSpec | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise CalibrationError(f"HandEyeCalibration.mode={self.mode!r}; allowed: {MODES}")
        if not self.camera:
            raise CalibrationError("HandEyeCalibration.camera must name the camera")
        want = "T_flange_cam" if self.mode == "eye_in_hand" else "T_base_cam"
        other = "T_base_cam" if want == "T_flange_cam" else "T_flange_cam"
        if getattr(self, want) is None or getattr(self, other) is not None:
            raise CalibrationError(f"a {self.mode} calibration sets {want} (only)")
        object.__setattr__(self, want, as_transform(getattr(self, want), want))
        if self.K is not None:
            K = np.asarray(self.K, dtype=np.float64)
            if K.shape != (3, 3) or not np.all(np.isfinite(K)):
                raise CalibrationError(f"HandEyeCalibration.K must be finite (3, 3), got {K.shape}")
            object.__setattr__(self, "K", K)
        if self.dist is not None:
            object.__setattr__(self, "dist", np.asarray(self.dist, dtype=np.float64).reshape(-1))
        if self.image_size is not None:
            object.__setattr__(self, "image_size", tuple(int(v) for v in self.image_size))

    def T_base_cam_at(self, T_base_flange: np.ndarray | None = None) -> np.ndarray:
        """The camera pose in the base frame (4, 4); eye-in-hand needs the flange pose then."""
        if self.mode == "eye_to_hand":
            return self.T_base_cam.copy()
        if T_base_flange is None:
            raise CalibrationError(
                f"camera {self.camera!r} is on the flange (eye_in_hand): its pose in the base "
                "frame needs T_base_flange (the robot joints at capture time)"
            )
        return as_transform(T_base_flange, "T_base_flange") @ self.T_flange_cam

    def to_json(self) -> dict:
        def arr(v):
            return None if v is None else np.asarray(v).tolist()

        return {
            "format": FILE_FORMAT,
            "mode": self.mode,
            "camera": self.camera,
            "T_flange_cam": arr(self.T_flange_cam),
            "T_base_cam": arr(self.T_base_cam),
            "T_board": arr(self.T_board),
            "method": self.method,
            "n_views": self.n_views,
            "residuals": None if self.residuals is None else self.residuals._asdict(),
            "per_method": {k: dict(v._asdict()) for k, v in self.per_method.items()},
            "K": arr(self.K),
            "dist": arr(self.dist),
            "image_size": None if self.image_size is None else list(self.image_size),
            "board": None if self.board is None else asdict(self.board),
            "meta": self.meta,
        }

    @classmethod
    def from_json(cls, doc: dict, source: str = "calibration") -> HandEyeCalibration:
        if not isinstance(doc, dict) or doc.get("format") != FILE_FORMAT:
            got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
            raise CalibrationError(f"{source}: not a {FILE_FORMAT} file (format {got!r})")
        try:
            nan = float("nan")
            res = doc.get("residuals")
            return cls(
                mode=doc["mode"],
                camera=doc["camera"],
                T_flange_cam=_T_or_none(doc.get("T_flange_cam")),
                T_base_cam=_T_or_none(doc.get("T_base_cam")),
                T_board=_T_or_none(doc.get("T_board")),
                method=str(doc.get("method", "manual")),
                n_views=int(doc.get("n_views", 0)),
                residuals=None
                if res is None
                else Residuals(**{k: (nan if v is None else v) for k, v in res.items()}),
                per_method={
                    k: Residuals(**{a: (nan if b is None else b) for a, b in v.items()})
                    for k, v in doc.get("per_method", {}).items()
                },
                K=_T_or_none(doc.get("K")),
                dist=_T_or_none(doc.get("dist")),
                image_size=doc.get("image_size"),
                board=None if doc.get("board") is None else CharucoBoardSpec(**doc["board"]),
                meta=dict(doc.get("meta", {})),
            )
        except (KeyError, TypeError, ValueError) as e:
            if isinstance(e, CalibrationError):
                raise CalibrationError(f"{source}: {e}") from e
            raise CalibrationError(f"{source}: malformed calibration file ({e!r})") from e

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(_nan_to_none(self.to_json()), indent=1, allow_nan=False))
        return p

    @classmethod
    def load(cls, path: str | Path) -> HandEyeCalibration:
        p = Path(path)
        if not p.is_file():
            raise CalibrationError(f"calibration file {p} does not exist")
        try:
            doc = json.loads(p.read_text())
        except json.JSONDecodeError as e:
            raise CalibrationError(f"{p}: not JSON ({e})") from e
        return cls.from_json(doc, str(p))


def calibration_from_solution(
    solution: HandEyeSolution,
    mode: str,
    camera: str,
    n_views: int,
    *,
    K: np.ndarray | None = None,
    dist: np.ndarray | None = None,
    image_size: tuple[int, int] | None = None,
    board: CharucoBoardSpec | None = None,
    meta: dict | None = None,
) -> HandEyeCalibration:
    key = "T_flange_cam" if mode == "eye_in_hand" else "T_base_cam"
    return HandEyeCalibration(
        mode=mode,
        camera=camera,
        T_board=solution.Z,
        method=solution.method,
        n_views=n_views,
        residuals=solution.residuals,
        per_method={k: v[0] for k, v in solution.per_method.items()},
        K=K,
        dist=dist,
        image_size=image_size,
        board=board,
        meta={**(meta or {}), **({"failed_methods": solution.failed} if solution.failed else {})},
        **{key: solution.X},
    )


def calibrate_from_images(
    mode: str,
    images: Sequence[np.ndarray],
    T_base_flange: Sequence[np.ndarray],
    spec: CharucoBoardSpec,
    K: np.ndarray,
    dist: np.ndarray | None = None,
    *,
    camera: str = "camera",
    skip_undetected: bool = False,
    min_views: int = 3,
    meta: dict | None = None,
) -> HandEyeCalibration:
    """Detect the board in every image, estimate its pose, solve and package the calibration.

    images[i] was taken at robot pose T_base_flange[i]. An image without the board raises
    BoardNotFoundError unless skip_undetected (then it is dropped and listed in meta).
    """

    if len(images) != len(T_base_flange):
        raise CalibrationError(f"{len(images)} images but {len(T_base_flange)} robot poses")
    dets, poses, flanges, skipped = [], [], [], []
    for i, (img, T) in enumerate(zip(images, T_base_flange, strict=True)):
        try:
            d = detect_board(img, spec, name=f"shot {i}")
            p = estimate_board_pose(d, K, dist, spec, name=f"shot {i}")
        except BoardNotFoundError:
            if not skip_undetected:
                raise
            skipped.append(i)
            continue
        dets.append(d)
        poses.append(p.T_cam_board)
        flanges.append(T)
    if len(dets) < max(3, min_views):
        raise TooFewViewsError(
            f"the board was found in {len(dets)} of {len(images)} shots (skipped {skipped}); "
            f"need >= {max(3, min_views)}"
        )
    sol = solve_hand_eye(mode, flanges, poses, detections=dets, K=K, dist=dist, min_views=min_views)
    info = dict(meta or {})
    info["skipped_shots"] = skipped
    return calibration_from_solution(
        sol,
        mode,
        camera,
        len(dets),
        K=K,
        dist=dist,
        image_size=dets[0].image_size,
        board=spec,
        meta=info,
    )
