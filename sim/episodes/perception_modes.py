"""Perception modes of an episode: the shipped model, the ground-truth oracle and the ablations.

Every mode reads a command with ``understand(text) -> CommandParse`` (raises NotUnderstood) and
answers ``locate(obs, parse) -> Perceived`` with the target in the robot base frame.

- ``trianguLang``: the shipped default Localizer (``LocalizerConfig()``: the trained backbone
  with geometric instance splitting and spatial selection; see perception/localizer.py for why
  the default has no decoder). Missing checkpoints run with random weights (``weights: random``
  in the record, and a warning): plumbing only.
- ``gasa``: the same with the shipped GASA decoder (``gasa_decoder.pt``), the paper's model.
- ``oracle``: perfect perception from the simulator's truth (``sim.episodes.grounding``): the
  true centre, extent and masks of the object the command names. Isolates manipulation.
- ``gt_masks`` (diagnostic): the oracle's object and true masks, but centroid, extent and points
  computed by the geometry provider and the Localizer's instance code: perfect segmentation,
  real geometry.
- ablations (issue 5), each needs its checkpoint ``decoder_<name>.pt`` in the checkpoint folder:
  ``no_gasa``, ``no_pe``, ``neither``, ``rbf``, ``cross_view``; ``backbone_alone`` runs the
  backbone with no decoder (needs ``sim_backbone.pt``; today the same pipeline as the default).

Geometry (``calibrated`` / ``posefree``): pose-free results are expressed in the base frame
through the known calibration of view 0 (``PoseFreeConfig(use_view0_pose=True)``), so the spatial
qualifiers are resolved in the robot convention; the other views' poses are withheld.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np

from manipulation.pick_target import PickTarget, apply_T, pick_target, target_from_points
from manipulation.robot_io import PipelineError, T_base_frame
from perception.backbones import build_backbone
from perception.capture import Capture, View
from perception.capture_state import read_geometry
from perception.centroid import fit_support_plane
from perception.geometry import PoseFreeConfig, PoseFreeProvider, build_provider
from perception.instances import build_instances
from perception.language.parse import CommandParse
from perception.localizer import CHECKPOINT_DIR, Localizer, LocalizerConfig
from perception.modeling.build import decoder_backbone_file, load_decoder
from sim.episodes.grounding import ground, understand_command, visible_objects
from sim.episodes.modes import ABLATIONS, GEOMETRIES, MODES
from sim.ground_truth import obstacle_outlines


class PerceptionMode(Protocol):
    """What an episode asks of perception (the shipped Localizer, an ablation, the oracle):
    read the command once, then locate its target in the base frame."""

    name: str
    geometry: str
    weights: str

    def understand(self, text: str) -> CommandParse:
        """The typed parse of a command; raises NotUnderstood."""
        ...

    def locate(self, obs: Observation, parse: CommandParse) -> Perceived: ...


class PerceptionModeError(ValueError):
    """Unknown or unavailable perception/geometry mode (the message lists what is available)."""


@dataclass(frozen=True)
class Observation:
    """What perception gets, plus the truth that only the oracle and the scoring may read.

    capture: perception.capture.Capture (world = base frame); gt_masks: view -> (H, W) int32
    instance ids; id_to_name: id -> object name; states: ObjectStates at capture time."""

    capture: object
    gt_masks: dict
    id_to_name: dict
    states: tuple = ()


class Perceived(NamedTuple):
    """A perception answer in the robot base frame, built by keyword.

    status: found / not_found / ambiguous; centroid_m (3,) fused centre [m]; centroid_view_m
    (3,) the paper's chosen-view estimate; extent_m (3,); masks (N, H, W) bool of the chosen
    object; points_m (M, 3) its 3D points; principal_axis_xy (2,); class_hint (vocabulary class
    from the command); obstacles_xy_m (K, 2) plan-view points of its neighbours; timings_s per
    stage [s]; detail: JSON-able extra (the Localizer's to_json, the oracle's reason);
    grasp_center_m (3,): where to grasp when it differs from centroid_m (body classes: the
    centre of the plan-view rectangle of the object's points, at the centroid's height);
    load_points_m (L, 3): scene points standing on or in the object (for a place);
    resting_points_m (R, 3): scene points over the middle of its top (a loaded box is refused)."""

    status: str
    message: str
    timings_s: dict
    detail: dict
    centroid_m: np.ndarray | None = None
    centroid_view_m: np.ndarray | None = None
    extent_m: np.ndarray | None = None
    masks: np.ndarray | None = None
    points_m: np.ndarray | None = None
    principal_axis_xy: np.ndarray | None = None
    class_hint: str | None = None
    obstacles_xy_m: np.ndarray | None = None
    grasp_center_m: np.ndarray | None = None
    load_points_m: np.ndarray | None = None
    resting_points_m: np.ndarray | None = None

    def pick_target(self) -> PickTarget:
        """The found target as the planner takes it (the same record the robot route builds)."""
        if self.centroid_m is None:
            raise ValueError(f"no target in a {self.status!r} answer")
        return PickTarget(
            centroid_m=np.asarray(self.centroid_m, float),
            centroid_view_m=self.centroid_view_m,
            grasp_center_m=self.grasp_center_m,
            extent_m=None if self.extent_m is None else tuple(float(v) for v in self.extent_m),
            principal_axis_xy=self.principal_axis_xy,
            object_points_m=self.points_m,
            obstacles_xy_m=self.obstacles_xy_m,
            load_points_m=self.load_points_m,
            resting_points_m=self.resting_points_m,
            class_hint=self.class_hint,
        )


class OracleMode:
    """Ground-truth perception (see module doc)."""

    name = "oracle"
    weights = "ground_truth"

    def __init__(self, geometry: str = "calibrated") -> None:
        self.geometry = geometry  # recorded only: the truth needs no geometry

    def understand(self, text: str) -> CommandParse:
        """The ground truth's reading of a command (every synonym of the scene vocabulary)."""
        return understand_command(text)

    def locate(self, obs: Observation, parse: CommandParse) -> Perceived:
        t0 = time.perf_counter()
        g = ground(parse, obs.states, visible_objects(obs.gt_masks, obs.id_to_name))
        detail = {"parsed": parse.to_json(), "reason": g.reason, "object": g.name}
        if g.status != "found":
            return Perceived(
                status=g.status,
                message=g.reason,
                timings_s={"total": time.perf_counter() - t0},
                detail=detail,
            )
        s = next(s for s in obs.states if s.name == g.name)
        iid = next(i for i, n in obs.id_to_name.items() if n == s.name)
        masks = np.stack([obs.gt_masks[v.name] == iid for v in obs.capture.views])
        outlines = obstacle_outlines(obs.states, s.name)
        return Perceived(
            status="found",
            message=f"ground truth: {g.reason}",
            centroid_m=s.center_world.copy(),
            centroid_view_m=s.center_world.copy(),
            extent_m=np.asarray(s.size_m, float),
            masks=masks,
            points_m=None,
            principal_axis_xy=s.T_world_obj[:2, 0].copy(),
            class_hint=s.cls,
            obstacles_xy_m=outlines,
            timings_s={"total": time.perf_counter() - t0},
            detail=detail,
        )


class GTMasksMode:
    """Perfect segmentation, real geometry: the oracle's object, but its centroid, extent and
    points come from its true masks through the geometry provider and the Localizer's own
    instance / centroid code (perception.instances). Separates mask quality from geometry and
    grasping."""

    name = "gt_masks"
    weights = "ground_truth_masks"

    def __init__(self, geometry: str = "calibrated") -> None:
        self.geometry = geometry
        self.provider = _provider(geometry)

    def understand(self, text: str) -> CommandParse:
        return understand_command(text)

    def locate(self, obs: Observation, parse: CommandParse) -> Perceived:
        t0 = time.perf_counter()
        o = OracleMode(self.geometry).locate(obs, parse)
        if o.status != "found":
            return o
        cap = LocalizerMode._capture_for_geometry(self, obs.capture)
        geo = read_geometry(cap, self.provider)  # as the Localizer reads it
        t1 = time.perf_counter()
        T = _frame_to_base(geo.frame, obs.capture)
        pts_w = np.nan_to_num(np.asarray(geo.points_world), nan=0.0)
        rng = np.random.default_rng(0)
        allp = pts_w[geo.valid]
        sub = allp[rng.choice(len(allp), min(len(allp), 6000), replace=False)]
        probs = o.masks[:, None].astype(np.float32)
        scores = (o.masks.reshape(len(o.masks), -1).sum(1) > 0).astype(float)[:, None]
        plane = fit_support_plane(sub, rng, viewpoints_m=geo.T_world_cam[:, :3, 3])
        inst = build_instances(probs, scores, pts_w, geo.valid, plane)
        timings = {"geometry": t1 - t0, "total": time.perf_counter() - t0}
        if not inst:
            return Perceived(
                status="not_found",
                message="no 3D instance from the true masks",
                timings_s=timings,
                detail=o.detail,
            )
        best = max(inst, key=lambda i: i.n_pixels)
        vc = best.view_centroids_m[int(np.argmax(best.view_scores))]
        target = target_from_points(
            apply_T(T, best.center_m),
            apply_T(T, pts_w[o.masks & geo.valid]),
            apply_T(T, allp),
            extent_m=np.asarray(best.extent_m, float),
            class_hint=o.class_hint,
            centroid_view_m=None if vc is None else apply_T(T, vc),
        )
        detail = dict(
            o.detail,
            extent_m=_list(best.extent_m),
            grasp_extent_m=_list(target.extent_m),
            n_instances=len(inst),
        )  # >1: the Localizer's merge split one object
        return perceived_from_target("found", o.message, target, o.masks, timings, detail)


def perceived_from_target(status, message, target: PickTarget, masks, timings, detail):
    """The Perceived of a found target (the PickTarget's fields under their episode names)."""
    return Perceived(
        status=status,
        message=message,
        centroid_m=target.centroid_m,
        centroid_view_m=target.centroid_view_m,
        extent_m=None if target.extent_m is None else np.asarray(target.extent_m, float),
        masks=masks,
        points_m=target.object_points_m,
        principal_axis_xy=target.principal_axis_xy,
        class_hint=target.class_hint,
        obstacles_xy_m=target.obstacles_xy_m,
        timings_s=timings,
        detail=detail,
        grasp_center_m=target.grasp_center_m,
        load_points_m=target.load_points_m,
        resting_points_m=target.resting_points_m,
    )


def _provider(geometry: str):
    if geometry == "posefree":
        return PoseFreeProvider(PoseFreeConfig(use_view0_pose=True))
    return build_provider("calibrated")


class LocalizerMode:
    """A Localizer (shipped model, an ablation or the backbone alone) on a geometry."""

    def __init__(self, name: str, localizer, geometry: str, weights: str) -> None:
        self.name, self.localizer, self.geometry, self.weights = name, localizer, geometry, weights

    def _capture_for_geometry(self, capture):
        if self.geometry == "calibrated":
            return capture

        views = tuple(
            View(v.name, v.rgb, v.depth_m, v.K, v.T_world_cam if k == 0 else None, v.keep_out)
            for k, v in enumerate(capture.views)
        )
        return Capture(views, capture.frame, dict(capture.meta))

    def understand(self, text: str) -> CommandParse:
        """The Localizer's reading of a command (its backbone's words and the lexicon)."""
        return self.localizer.understand(text)

    def locate(self, obs: Observation, parse: CommandParse) -> Perceived:
        cap = self._capture_for_geometry(obs.capture)
        res = self.localizer.locate(cap, parse)
        detail = res.to_json()
        timings = dict(res.timings_s)
        if res.centroid_m is None:
            return Perceived(
                status=res.status, message=res.message, timings_s=timings, detail=detail
            )
        geo = self.localizer.set_capture(cap).geometry  # cached: no recomputation
        target = pick_target(res, geo, _frame_to_base(res.frame, obs.capture), parse)
        detail["grasp_shape"] = {
            "axis_xy": _list(target.principal_axis_xy),
            "extent_m": _list(target.extent_m),
        }
        return perceived_from_target(res.status, res.message, target, res.masks, timings, detail)


def _frame_to_base(frame: str, capture) -> np.ndarray:
    """T_base_frame (4, 4) of perception's frame, as the robot maps it (world = base)."""
    try:
        return T_base_frame(frame, capture, {})[0]
    except PipelineError as e:
        raise PerceptionModeError(f"cannot map perception frame {frame!r}: {e}") from e


def _list(x):
    return None if x is None else [float(v) for v in np.asarray(x).ravel()]


@dataclass(frozen=True)
class ModeSpec:
    """name, geometry, checkpoint_dir (None = perception/checkpoints)."""

    name: str = "trianguLang"
    geometry: str = "calibrated"
    checkpoint_dir: str | None = None
    extra: dict = field(default_factory=dict)
    backbone: str = "sim"  # another backbone, or weights / da3: sim.episodes.weights_mode
    backbone_weights: str | None = None
    geometry_weights: str | None = None
    geometry_preset: str | None = None

    @property
    def with_weights(self) -> bool:
        """A Localizer built from named weights rather than the shipped checkpoints."""
        return self.backbone != "sim" or self.backbone_weights is not None or self.geometry == "da3"

    def __post_init__(self) -> None:
        if self.name not in MODES:
            raise PerceptionModeError(
                f"unknown perception mode {self.name!r}; modes: {list(MODES)}; available now: "
                f"{available_modes(self.checkpoint_dir)}"
            )
        if self.geometry not in (*GEOMETRIES, "da3"):
            raise PerceptionModeError(
                f"unknown geometry {self.geometry!r}; allowed: {[*GEOMETRIES, 'da3']}"
            )


def checkpoint_dir(path: str | None = None) -> Path:
    return Path(path) if path is not None else CHECKPOINT_DIR


def _decoder_file(ck: Path, name: str) -> Path | None:
    names = ("decoder.pt", "gasa_decoder.pt") if name == "gasa" else (f"decoder_{name}.pt",)
    return next((ck / n for n in names if (ck / n).is_file()), None)


def available_modes(path: str | None = None) -> list[str]:
    """Modes that can run now with the checkpoints in ``path`` (trianguLang always runs)."""
    ck = checkpoint_dir(path)
    out = ["trianguLang", "oracle", "gt_masks"]
    out += [a for a in ("gasa", *ABLATIONS) if _decoder_file(ck, a) is not None]
    if (ck / "sim_backbone.pt").is_file():
        out.append("backbone_alone")
    return out


def build_mode(spec: ModeSpec):
    """The perception object of a mode (built once per worker; Localizers are reused)."""
    if spec.name == "oracle":
        return OracleMode(spec.geometry)
    if spec.name == "gt_masks":
        return GTMasksMode(spec.geometry)
    if spec.with_weights:
        from sim.episodes.weights_mode import build_weights_mode

        return build_weights_mode(spec)

    ck = checkpoint_dir(spec.checkpoint_dir)
    bb = ck / "sim_backbone.pt"
    if spec.name == "trianguLang":
        decoder = LocalizerConfig().decoder
    else:
        decoder = "none" if spec.name == "backbone_alone" else "gasa"
    lookup = "gasa" if spec.name == "trianguLang" else spec.name
    dec_file = _decoder_file(ck, lookup) if decoder == "gasa" else None
    missing = []
    if spec.name != "trianguLang":
        if not bb.is_file():
            missing.append(str(bb))
        if decoder == "gasa" and dec_file is None:
            want = "gasa_decoder.pt" if spec.name == "gasa" else f"decoder_{spec.name}.pt"
            missing.append(str(ck / want))
    if missing:
        raise PerceptionModeError(
            f"perception mode {spec.name!r} needs {', '.join(missing)} (missing); "
            f"available modes: {available_modes(spec.checkpoint_dir)}"
        )
    dec = None
    if decoder != "none":
        dec = load_decoder(dec_file and str(dec_file), LocalizerConfig().decoder_config)
    if dec_file is not None:  # the backbone its features came from, where it names one
        try:
            bb = decoder_backbone_file(dec_file, dec) or bb
        except FileNotFoundError as e:
            raise PerceptionModeError(str(e)) from None
    weights = (
        "trained" if bb.is_file() and (dec_file is not None or decoder == "none") else "random"
    )
    if weights == "random":
        print(
            f"warning: perception mode {spec.name!r}: no trained checkpoints in {ck} "
            "(sim_backbone.pt, gasa_decoder.pt): RANDOM weights, results are plumbing only",
            file=sys.stderr,
        )
    cfg = LocalizerConfig(
        backbone_weights=str(bb) if bb.is_file() else None,
        decoder=decoder,
        decoder_checkpoint=None if dec_file is None else str(dec_file),
        geometry=spec.geometry,
    )
    backbone = build_backbone("sim", **({"checkpoint": str(bb)} if bb.is_file() else {}))
    provider = _provider(spec.geometry)
    return LocalizerMode(spec.name, Localizer(backbone, dec, provider, cfg), spec.geometry, weights)
