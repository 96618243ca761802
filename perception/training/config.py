"""The recipe file of ``triangulang train --config FILE`` (YAML), validated on load.

Top level: name, out (run folder), train_data / val_data (datagen folders), seed, threads,
ship (folder the final checkpoints are copied to, or null), classes (``base``: the trained
world's eight; ``all``: the shifted world's novel classes too, see ``CLASS_SETS``), base (a
run folder whose text cache, pretrain/ and cache/ the decoder stage uses: ablations share one
backbone), and the stages:
- pretrain: backbone widths, batch_size (views), phrases_per_image, aux_weight (dense class /
  colour loss; 0 = no aux head), max_scenes, crop, val_every, train (a TrainConfig mapping);
- finetune (optional): the pretrained backbone trained on more worlds: data (datagen folders,
  max_scenes of each), val_data (folders reported beside val_data), zoom_max / p_zoom (views
  seen up to that many times closer), sensor (colour-sensor jitter), batch_size,
  phrases_per_image, aux_weight, crop, val_every, calibrate_data (more training folders for the
  presence calibration), init (a backbone checkpoint to start from instead of pretrain/'s),
  context_width (grow a stride-16 context stage first), train; without it the backbone is
  pretrain's;
- cache: max_scenes (train scenes whose frozen-backbone features are cached), val_scenes;
- decoder: config (registry name), overrides, n_views, batch_size, frame_aug (probability of
  expressing positions in the first view's camera frame, as pose-free geometry does),
  train (TrainConfig), val_every;
- backbone (optional): {name, weights}: the frozen backbone whose features the decoder trains
  on (default: the sim backbone the recipe itself trains); another registered backbone (sam3)
  is used as it is: no text / pretrain / finetune stage, its own feature cache.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import yaml

from perception.training.loop import TrainConfig
from perception.training.matching import QUALITIES


def _train_cfg(d: dict | None, seed: int, threads: int) -> TrainConfig:
    d = dict(d or {})
    unknown = set(d) - {f.name for f in fields(TrainConfig)}
    if unknown:
        raise ValueError(f"unknown train keys {sorted(unknown)}")
    d.setdefault("seed", seed)
    d.setdefault("threads", threads)
    return TrainConfig(
        **{
            k: (float(v) if k in ("lr", "weight_decay", "min_lr_ratio", "grad_clip") else v)
            for k, v in d.items()
        }
    )


@dataclass(frozen=True)
class PretrainStage:
    widths: tuple[int, int, int, int] = (16, 32, 64, 128)
    batch_size: int = 32
    max_scenes: int | None = None
    crop: int | None = None
    phrases_per_image: int = 1
    aux_weight: float = 0.0
    val_every: int = 500
    train: TrainConfig = field(default_factory=lambda: TrainConfig(lr=1e-3, weight_decay=1e-4))

    def __post_init__(self) -> None:
        if self.batch_size < 1:
            raise ValueError(f"pretrain.batch_size must be >= 1, got {self.batch_size}")
        if self.phrases_per_image < 1:
            raise ValueError(f"pretrain.phrases_per_image must be >= 1: {self.phrases_per_image}")
        if self.aux_weight < 0:
            raise ValueError(f"pretrain.aux_weight must be >= 0, got {self.aux_weight}")


@dataclass(frozen=True)
class FinetuneStage:
    data: tuple[Path, ...] = ()
    max_scenes: int | None = None
    val_data: tuple[Path, ...] = ()
    zoom_max: float = 1.0
    p_zoom: float = 0.5
    sensor: bool = False
    batch_size: int = 16
    phrases_per_image: int = 4
    aux_weight: float = 0.5
    crop: int | None = None
    val_every: int = 500
    # training folders whose scenes join data/train's in the presence calibration (shifted
    # worlds: the threshold is then fitted on the worlds the backbone was trained for)
    calibrate_data: tuple[Path, ...] = ()
    # > 0: the backbone grown by a stride-16 context stage of this width before training
    # (perception.backbones.sim_backbone.grow_context), unless it has one
    context_width: int = 0
    # the backbone checkpoint to start from (e.g. the shipped one); default: pretrain/'s
    init: Path | None = None
    # the probability that a training phrase is a lookalike absent one (perception/training/
    # lookalikes.py), drawn by the starting backbone's class confusion on confusion_scenes
    hard_absent: float = 0.0
    confusion_scenes: int = 150
    train: TrainConfig = field(default_factory=lambda: TrainConfig(lr=3e-4, weight_decay=1e-4))

    def __post_init__(self) -> None:
        if not self.data:
            raise ValueError("finetune.data: at least one datagen folder")
        if self.context_width < 0:
            raise ValueError(f"finetune.context_width must be >= 0, got {self.context_width}")
        if self.zoom_max < 1.0 or not 0.0 <= self.p_zoom <= 1.0:
            raise ValueError("finetune: zoom_max >= 1 and p_zoom in [0, 1]")
        if not 0.0 <= self.hard_absent < 1.0 or self.confusion_scenes < 1:
            raise ValueError("finetune: hard_absent in [0, 1) and confusion_scenes >= 1")


@dataclass(frozen=True)
class CacheStage:
    max_scenes: int = 800
    val_scenes: int = 300

    def __post_init__(self) -> None:
        if self.max_scenes < 1 or self.val_scenes < 1:
            raise ValueError("cache.max_scenes and cache.val_scenes must be >= 1")


@dataclass(frozen=True)
class DecoderStage:
    config: str = "sim"
    overrides: dict = field(default_factory=dict)
    n_views: int = 4
    batch_size: int = 4
    frame_aug: float = 0.5
    val_every: int = 500
    # the confidences' quality target (perception.training.matching.QUALITIES)
    quality: str = "matched"
    train: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        if self.n_views < 1 or self.batch_size < 1 or not 0 <= self.frame_aug <= 1:
            raise ValueError("decoder: n_views, batch_size >= 1 and frame_aug in [0, 1]")
        if self.quality not in QUALITIES:
            raise ValueError(f"decoder.quality {self.quality!r}; allowed: {list(QUALITIES)}")


@dataclass(frozen=True)
class BackboneChoice:
    """name: a registered backbone; weights: its local weights (sam3 needs them; the sim
    backbone's are the run's own pretrain / finetune checkpoint)."""

    name: str = "sim"
    weights: str | None = None

    def __post_init__(self) -> None:
        from perception.backbones import BACKBONES

        if self.name not in BACKBONES:
            raise ValueError(f"backbone {self.name!r}; registered: {sorted(BACKBONES)}")
        if self.name == "sim" and self.weights is not None:
            raise ValueError("backbone sim: the run trains its own; drop backbone.weights")
        if self.name != "sim" and self.weights is None:
            raise ValueError(f"backbone {self.name} needs weights (a local checkpoint folder)")


# the classes a recipe's queries name: the in-distribution world's, or with the shapes axis's
# novel classes (banana, apple, ...) as trained classes too
CLASS_SETS = ("base", "all")


@dataclass(frozen=True)
class RecipeConfig:
    name: str
    out: Path
    train_data: Path
    val_data: Path
    seed: int = 0
    threads: int = 2
    ship: Path | None = None
    base: Path | None = None
    pretrain: PretrainStage = field(default_factory=PretrainStage)
    finetune: FinetuneStage | None = None
    cache: CacheStage = field(default_factory=CacheStage)
    decoder: DecoderStage = field(default_factory=DecoderStage)
    backbone: BackboneChoice = field(default_factory=BackboneChoice)
    classes: str = "base"

    def __post_init__(self) -> None:
        if self.classes not in CLASS_SETS:
            raise ValueError(f"classes {self.classes!r}; allowed: {list(CLASS_SETS)}")
        if self.backbone.name != "sim" and self.finetune is not None:
            raise ValueError(f"finetune trains the sim backbone; {self.backbone.name} is frozen")


_TOP = {
    "name",
    "out",
    "train_data",
    "val_data",
    "seed",
    "threads",
    "ship",
    "base",
    "pretrain",
    "finetune",
    "cache",
    "decoder",
    "backbone",
    "classes",
}


def load_config(path: str | Path, **overrides) -> RecipeConfig:
    """Read and validate a recipe; ``overrides`` replace top-level keys (e.g. out=...)."""
    raw = yaml.safe_load(Path(path).read_text()) or {}
    raw.update({k: v for k, v in overrides.items() if v is not None})
    raw.setdefault("base", None)
    unknown = set(raw) - _TOP
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}; allowed: {sorted(_TOP)}")
    for key in ("name", "out", "train_data", "val_data"):
        if key not in raw:
            raise ValueError(f"{path}: missing required key {key!r}")
    seed, threads = int(raw.get("seed", 0)), int(raw.get("threads", 2))
    pre = dict(raw.get("pretrain") or {})
    pre_train = _train_cfg(
        {"lr": 1e-3, "weight_decay": 1e-4, **(pre.pop("train", {}) or {})}, seed, threads
    )
    if "widths" in pre:
        pre["widths"] = tuple(pre["widths"])
    fine = None
    if raw.get("finetune"):
        ft = dict(raw["finetune"])
        ft_train = _train_cfg(
            {"lr": 3e-4, "weight_decay": 1e-4, **(ft.pop("train", {}) or {})}, seed, threads
        )
        for k in ("data", "val_data", "calibrate_data"):
            ft[k] = tuple(Path(p) for p in ft.get(k) or ())
        if ft.get("init"):
            ft["init"] = Path(ft["init"])
        fine = FinetuneStage(train=ft_train, **ft)
    dec = dict(raw.get("decoder") or {})
    dec_train = _train_cfg(dec.pop("train", {}), seed + 1, threads)
    return RecipeConfig(
        name=str(raw["name"]),
        out=Path(raw["out"]),
        train_data=Path(raw["train_data"]),
        val_data=Path(raw["val_data"]),
        seed=seed,
        threads=threads,
        ship=Path(raw["ship"]) if raw.get("ship") else None,
        base=Path(raw["base"]) if raw.get("base") else None,
        pretrain=PretrainStage(train=pre_train, **pre),
        finetune=fine,
        cache=CacheStage(**(raw.get("cache") or {})),
        decoder=DecoderStage(train=dec_train, **dec),
        backbone=BackboneChoice(**(raw.get("backbone") or {})),
        classes=str(raw.get("classes", "base")),
    )


def recipe_vocabulary(cfg: RecipeConfig):
    """The query vocabulary of a recipe's stages: ``scenes/objects.yaml``'s, with the novel
    classes as trained ones under ``classes: all``."""
    from perception.training.vocab import load_vocabulary

    vocab = load_vocabulary()
    return vocab.with_novel() if cfg.classes == "all" else vocab


def backbone_dir(cfg: RecipeConfig) -> Path:
    """The folder of the run's final backbone (``sim_backbone.pt``, ``metrics.json``): its own
    finetune/ when the recipe has that stage; for a run on another's backbone (``base``), the
    base run's finetune/ when it holds a backbone, else its pretrain/; else its own pretrain/."""
    if cfg.finetune is not None:
        return cfg.out / "finetune"
    if cfg.base is None:
        return cfg.out / "pretrain"
    ft = cfg.base / "finetune"
    return ft if (ft / "sim_backbone.pt").exists() else cfg.base / "pretrain"


def cache_dir(cfg: RecipeConfig) -> Path:
    """The feature cache of the run's backbone: a base run's (shared by ablations) unless this
    run finetunes a backbone of its own."""
    return (cfg.base if cfg.base is not None and cfg.finetune is None else cfg.out) / "cache"
