"""What one evaluation query runs through (eval.py): the shipped ``Localizer`` itself, so the
numbers are those of the code episodes run (instance merging, consensus scores, presence gates
of target and reference, ambiguity, spatial selection).

A ``Variant`` is a name and a decoder (a GASA checkpoint, or None: the backbone's semantic mask
split into connected components, the shipped default). ``SceneContext`` holds one val scene's
rig views as a calibrated capture (known poses, world frame) and a pose-free one (depth and K
only, poses estimated; frame "cam:v0")."""

from __future__ import annotations

from dataclasses import dataclass

from perception.capture import Capture, View
from perception.geometry import build_provider
from perception.instances import InstanceConfig
from perception.localizer import Localizer, LocalizerConfig
from perception.result import LocateResult

RIG_VIEWS = (0, 1, 2, 3)
GEOMETRIES = ("calibrated", "posefree")


@dataclass(frozen=True)
class Variant:
    """name: the table row; decoder: a loaded GASA decoder or None (backbone alone);
    posefree: also evaluated with pose-free geometry; lexicon: unseen words mapped onto the
    backbone's trained words by WordNet (perception.language), as the shipped Localizer does."""

    name: str
    decoder: object | None = None
    posefree: bool = False
    lexicon: bool = True


def scene_capture(scene, views, with_poses: bool = True) -> Capture:
    """A datagen scene's ``views`` as a capture (names "v<i>"; poses withheld if asked)."""
    return Capture(
        tuple(
            View(
                f"v{i}",
                scene.rgb[i],
                scene.depth_m[i],
                scene.K[i],
                scene.T_world_cam[i] if with_poses else None,
            )
            for i in views
        )
    )


class SceneContext:
    """One val scene's rig views as captures, and the GT object centres in each frame [m]."""

    def __init__(self, scene, posefree: bool):
        v = list(RIG_VIEWS)
        self.scene, self.views = scene, v
        self.hw = scene.rgb.shape[1:3]
        self.gt_masks = scene.mask[v]

        self.captures = {"calibrated": scene_capture(scene, v)}
        c = scene.objects.center_m
        self.centres_m = {"calibrated": c}
        if posefree:
            self.captures["posefree"] = scene_capture(scene, v, with_poses=False)
            T0 = scene.T_world_cam[v[0]]  # the pose-free frame is view 0's camera
            self.centres_m["posefree"] = (c - T0[:3, 3]) @ T0[:3, :3]


class Evaluator:
    """One Localizer per (variant, geometry), all sharing one backbone (whose image features
    are cached by content, so a scene's views are encoded once)."""

    def __init__(self, backbone, variants, instances: InstanceConfig | None = None):
        instances = instances or InstanceConfig()
        self.variants = list(variants)
        self.localizers: dict[tuple[str, str], Localizer] = {}
        for var in self.variants:
            dec = "none" if var.decoder is None else "gasa"
            for g in GEOMETRIES if var.posefree else GEOMETRIES[:1]:
                # "wordnet" is strict: a table never silently loses the lexicon
                lex = "wordnet" if var.lexicon else "none"
                cfg = LocalizerConfig(decoder=dec, geometry=g, instances=instances, lexicon=lex)
                self.localizers[var.name, g] = Localizer(
                    backbone, var.decoder, build_provider(g), cfg
                )

    def run(self, var: Variant, ctx: SceneContext, geometry: str, text: str) -> LocateResult:
        """Raises GeometryError when pose-free geometry cannot pose the views."""
        loc = self.localizers[var.name, geometry]
        return loc.locate(ctx.captures[geometry], text, keep_proposals=True)
