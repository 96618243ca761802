"""``triangulang train --config FILE [--resume] [--stage S]``: the whole embedded-model recipe.

Stages (all by default, in order; each resumes from its own folder under ``out``):
  text      MiniLM features of every phrase (out/text_cache.pt)
  pretrain  the sim backbone alone, single-view text-conditioned segmentation (out/pretrain/)
  finetune  (when the recipe has it) that backbone on more worlds: shifted scenes, wrist
            viewpoints, closer views and sensor jitter (out/finetune/); later stages use it
  cache     frozen-backbone image features of train / val views (out/cache/)
  decoder   the GASA decoder on multi-view samples over the cache (out/decoder/)
  calibrate presence rule + threshold chosen on TRAINING samples, stored in the decoder file;
            and (when the run owns its backbone) the decoder-free Localizer's rule, which
            ``ship`` stores in the backbone file
  ship      copy backbone + decoder checkpoints to ``ship`` (the Localizer's default)
Under ``torchrun`` (WORLD_SIZE set) pretrain and decoder run DDP; the other stages run on rank 0.
With another registered backbone (recipe ``backbone: {name: sam3, weights: DIR}`` or ``train
--backbone sam3 --backbone-weights DIR``) that backbone stays frozen as it is: text, pretrain and
finetune have nothing to do, cache stores its image features (backbone_cache.py), decoder and
calibrate condition them through it, ship copies the decoder alone.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from perception.training.config import backbone_dir, recipe_vocabulary

STAGES = ("text", "pretrain", "finetune", "cache", "decoder", "calibrate", "ship")
BACKBONE_FILE = "sim_backbone.pt"
DECODER_FILE = "gasa_decoder.pt"


def _rank0() -> bool:
    import os

    return int(os.environ.get("RANK", "0")) == 0


def _sim(cfg, stage: str) -> bool:
    """Whether a sim-backbone stage applies (it says so when the recipe's backbone is frozen)."""
    if cfg.backbone.name == "sim":
        return True
    print(f"{stage}: nothing to do, the {cfg.backbone.name} backbone is used frozen as it is")
    return False


def run_text(cfg):
    if not _sim(cfg, "text"):
        return None
    from perception.training.textcache import TextCache

    return TextCache.load_or_build((cfg.base or cfg.out) / "text_cache.pt", recipe_vocabulary(cfg))


def run_pretrain(cfg, resume: bool, progress: bool) -> Path:
    import dataclasses

    import torch

    from perception.backbones.sim_backbone import SimBackboneConfig, SimBackboneNet, save_checkpoint
    from perception.training.loop import train
    from perception.training.pretrain import PretrainTask, ViewStore, evaluate_backbone

    if not _sim(cfg, "pretrain"):
        return None
    st = cfg.pretrain
    out = cfg.out / "pretrain"
    vocab = recipe_vocabulary(cfg)
    text = run_text(cfg)
    torch.manual_seed(st.train.seed)
    n_aux = (len(vocab.classes), len(vocab.colors)) if st.aux_weight > 0 else (0, 0)
    net = SimBackboneNet(
        SimBackboneConfig(widths=st.widths, aux_classes=n_aux[0], aux_colors=n_aux[1])
    )
    net.to(memory_format=torch.channels_last)
    store = ViewStore.load(cfg.train_data, st.max_scenes)
    val = ViewStore.load(cfg.val_data, 100)
    task = PretrainTask(
        net,
        store,
        text,
        vocab,
        st.batch_size,
        st.train.seed,
        crop=st.crop,
        phrases_per_image=st.phrases_per_image,
        aux_weight=st.aux_weight,
    )
    log = {
        "train_scenes": int(store.rgb.shape[0]),
        "train_views": int(store.rgb.shape[0] * store.rgb.shape[1]),
    }
    train(
        task,
        st.train,
        out,
        resume=resume,
        show_progress=progress,
        validate=lambda m: evaluate_backbone(m, val, text, vocab, "val", n=192),
        val_every=st.val_every,
    )
    if _rank0():
        net.eval()
        metrics = {
            **log,
            **evaluate_backbone(net, val, text, vocab, "val", n=512),
            "train_config": dataclasses.asdict(st.train),
        }
        (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
        save_checkpoint(net, out / BACKBONE_FILE, vocabulary=vocab.trained_words())
    return out / BACKBONE_FILE


def run_finetune(cfg, resume: bool, progress: bool) -> Path | None:
    """The pretrained backbone (its weights, aux head included) trained further on
    ``finetune.data``; None when the recipe has no finetune stage."""
    import dataclasses

    import torch

    from perception.backbones.sim_backbone import grow_context, save_checkpoint, widen_aux_classes
    from perception.training.cache import load_backbone_net
    from perception.training.loop import train
    from perception.training.pretrain import PretrainTask, ViewStore, evaluate_backbone

    st = cfg.finetune
    if st is None:
        return None
    out = cfg.out / "finetune"
    init = st.init or (cfg.base or cfg.out) / "pretrain" / BACKBONE_FILE
    if not Path(init).is_file():  # before the text table: that may take minutes to build
        raise FileNotFoundError(f"finetune: no backbone checkpoint {init} to start from")
    vocab = recipe_vocabulary(cfg)
    text = run_text(cfg)
    torch.manual_seed(st.train.seed)
    net = load_backbone_net(init, train_mode=True)
    if net.aux_head is not None and net.cfg.aux_classes < len(vocab.classes):
        widen_aux_classes(net, len(vocab.classes))  # classes: all: the novel ones appended
    if st.context_width and not net.cfg.context_width:
        net = grow_context(net, st.context_width)
    store = ViewStore.load_many(st.data, st.max_scenes)
    vals = {"val": ViewStore.load(cfg.val_data, 100)}
    vals.update({f"val_{Path(p).name}": ViewStore.load(p, 100) for p in st.val_data})
    confusion = _confusion(net, store, text, vocab, st, out) if st.hard_absent else None
    task = PretrainTask(
        net, store, text, vocab, st.batch_size, st.train.seed, crop=st.crop,
        phrases_per_image=st.phrases_per_image, aux_weight=st.aux_weight,
        zoom_max=st.zoom_max, p_zoom=st.p_zoom, sensor=st.sensor,
        hard_absent=st.hard_absent, confusion=confusion,
    )  # fmt: skip

    def validate(m, n=192):  # keys "miou", "shift_wrist_miou", ... (one set per folder)
        res = {}
        for name, v in vals.items():
            got = evaluate_backbone(m, v, text, vocab, "val", n=n)
            res.update({(k if name == "val" else f"{name[4:]}_{k}"): x for k, x in got.items()})
        return res

    train(task, st.train, out, resume=resume, show_progress=progress, validate=validate,
          val_every=st.val_every)  # fmt: skip
    if _rank0():
        net.eval()
        metrics = {
            "train_scenes": int(store.rgb.shape[0]),
            "train_views": int(store.rgb.shape[0] * store.rgb.shape[1]),
            "data": [str(p) for p in st.data],
            **validate(net, 512),
            "train_config": dataclasses.asdict(st.train),
        }
        (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
        save_checkpoint(net, out / BACKBONE_FILE, vocabulary=vocab.trained_words())
    return out / BACKBONE_FILE


def _confusion(net, store, text, vocab, st, out: Path):
    """The starting backbone's class confusion (``lookalikes.class_confusion``), computed once
    and kept in ``out/confusion.json`` (a resumed run draws the same lookalikes)."""
    import numpy as np

    from perception.training.lookalikes import class_confusion

    path = out / "confusion.json"
    if path.is_file():
        blob = json.loads(path.read_text())
        if blob["classes"] == list(vocab.classes):
            return np.asarray(blob["confusion"])
    # rounded as stored, so a resumed run draws from the same weights
    conf = class_confusion(net, store, text, vocab, st.confusion_scenes, st.train.seed).round(4)
    if _rank0():
        out.mkdir(parents=True, exist_ok=True)
        blob = {"classes": list(vocab.classes), "confusion": conf.tolist()}
        path.write_text(json.dumps(blob, indent=1))
    return conf


def run_cache(cfg, progress: bool) -> Path:
    from perception.training.cache import build_cache

    out = cfg.out / "cache"
    if cfg.backbone.name != "sim":
        from perception.training.backbone_cache import build_backbone_cache
        from perception.training.decoder_task import recipe_backbone

        if _rank0():
            bb, w = recipe_backbone(cfg), cfg.backbone.weights
            build_backbone_cache(bb, cfg.train_data, out / "train", cfg.cache.max_scenes, w,
                                 progress)  # fmt: skip
            build_backbone_cache(bb, cfg.val_data, out / "val", cfg.cache.val_scenes, w, progress)
        return out
    bb = backbone_dir(cfg) / BACKBONE_FILE
    if _rank0():
        build_cache(bb, cfg.train_data, out / "train", cfg.cache.max_scenes, progress)
        build_cache(bb, cfg.val_data, out / "val", cfg.cache.val_scenes, progress)
    return out


def run_decoder(cfg, resume: bool, progress: bool) -> Path:
    from perception.training.decoder_task import train_decoder

    return train_decoder(cfg, resume, progress)


def run_calibrate(cfg) -> dict:
    import json

    import torch

    from perception.modeling.build import load_decoder
    from perception.training.calibrate import calibrate_presence
    from perception.training.decoder_task import training_features

    if not _rank0():
        return {}
    path = cfg.out / "decoder" / DECODER_FILE
    owns_backbone = cfg.backbone.name == "sim" and (cfg.base is None or cfg.finetune is not None)
    if not path.exists() and cfg.finetune is not None:
        # a finetune recipe without the decoder stages: the decoder-free Localizer only
        return run_calibrate_backbone(cfg)
    decoder = load_decoder(str(path))
    cal = calibrate_presence(decoder, training_features(cfg, "train"), recipe_vocabulary(cfg))
    if cfg.backbone.name == "sim":
        # through the Localizer as well (its 3D instances' consensus): the better rule by
        # held-out balanced accuracy, both on training scenes
        loc_cal = _calibrate_through_localizer(cfg, decoder)
        print(
            f"decoder presence: outputs {cal['rule']} {cal['heldout_balanced_acc']:.3f}, "
            f"Localizer {loc_cal['rule']} {loc_cal['heldout_balanced_acc']:.3f}"
        )
        if loc_cal["heldout_balanced_acc"] > cal["heldout_balanced_acc"]:
            cal = {**loc_cal, "outputs_rules": cal}
        else:
            cal = {**cal, "localizer_rules": loc_cal}
    blob = torch.load(path, map_location="cpu", weights_only=True)
    torch.save(with_presence(blob, presence_keys(cal)), path)
    m = cfg.out / "decoder" / "metrics.json"
    metrics = json.loads(m.read_text()) if m.exists() else {}
    metrics["presence_calibration"] = cal
    m.write_text(json.dumps(metrics, indent=1))
    print(f"presence calibration: {cal}")
    if owns_backbone:  # calibrate the decoder-free Localizer too
        run_calibrate_backbone(cfg)
    return cal


def _calibrate_through_localizer(cfg, decoder) -> dict:
    """The decoder's presence rule fitted through the Localizer on the run's training scenes
    (calibrate_localizer.py: rig and free viewpoints)."""
    from perception.backbones.sim_backbone import SimBackbone
    from perception.training.calibrate_localizer import calibrate_backbone_presence

    backbone = SimBackbone(checkpoint=backbone_dir(cfg) / BACKBONE_FILE)
    # fewer scenes than the backbone's (150 x 3 seeds): a decoder's proposals cost ~5x more to
    # merge, and 60 scenes give ~700 phrases, half of them to fit a threshold on
    return calibrate_backbone_presence(backbone, cfg.train_data, n_scenes=60, seeds=(0,),
                                       decoder=decoder, vocab=recipe_vocabulary(cfg))  # fmt: skip


def run_calibrate_backbone(cfg) -> dict:
    """The Localizer without a decoder, on training scenes (calibrate_localizer.py); the
    result goes into pretrain/metrics.json, which ``ship`` reads."""
    import json

    from perception.backbones.sim_backbone import SimBackbone
    from perception.training.calibrate_localizer import calibrate_backbone_presence

    backbone = SimBackbone(checkpoint=backbone_dir(cfg) / BACKBONE_FILE)
    more = cfg.finetune.calibrate_data if cfg.finetune is not None else ()
    cal = calibrate_backbone_presence(backbone, cfg.train_data, moving_root=_wrist_data(cfg),
                                      vocab=recipe_vocabulary(cfg), more_roots=more)  # fmt: skip
    m = backbone_dir(cfg) / "metrics.json"
    metrics = json.loads(m.read_text()) if m.exists() else {}
    metrics["presence_calibration"] = cal
    m.write_text(json.dumps(metrics, indent=1))
    print(f"backbone presence calibration: {cal}")
    return cal


def _wrist_data(cfg) -> Path | None:
    """The finetune stage's in-distribution wrist-viewpoint folder (``datagen --viewpoints
    wrist``, no shift), where a moving camera's presence threshold is fitted; else None."""
    for root in cfg.finetune.data if cfg.finetune is not None else ():
        man = Path(root) / "manifest.json"
        if man.exists():
            m = json.loads(man.read_text())
            if m.get("viewpoints") == "wrist" and not m.get("shift"):
                return Path(root)
    return None


PRESENCE_KEYS = ("presence_rule", "presence_threshold", "presence_thresholds", "presence_weights")


def with_presence(blob: dict, presence: dict) -> dict:
    """A checkpoint blob with its presence keys replaced by ``presence``'s (a rule's stale
    thresholds or weights never outlive it)."""
    if not presence:
        return blob
    return {**{k: v for k, v in blob.items() if k not in PRESENCE_KEYS}, **presence}


def _backbone_presence(metrics_path: Path) -> dict:
    """The calibrated presence rule of the Localizer without a decoder (run_calibrate_backbone's
    result in pretrain/metrics.json); {} when there is none."""
    import json

    if not metrics_path.exists():
        return {}
    cal = json.loads(metrics_path.read_text()).get("presence_calibration")
    return presence_keys(cal) if cal else {}


def presence_keys(cal: dict) -> dict:
    """A presence calibration's result (calibrate_localizer / calibrate) as the checkpoint keys
    ``perception.presence.PresenceCalibration.from_checkpoint`` reads."""
    out = {"presence_rule": cal["rule"], "presence_threshold": float(cal["threshold"])}
    if cal.get("weights"):
        out["presence_weights"] = [float(w) for w in cal["weights"]]
    if cal.get("rig_thresholds"):
        out["presence_thresholds"] = {k: float(v) for k, v in cal["rig_thresholds"].items()}
    return out


def _ship_decoder(cfg) -> None:
    """A float16 copy of the run's decoder in ``cfg.ship`` (the loaders cast back)."""
    import torch

    blob = torch.load(cfg.out / "decoder" / DECODER_FILE, map_location="cpu", weights_only=True)
    torch.save(in_float16(blob), cfg.ship / DECODER_FILE)


def in_float16(blob: dict) -> dict:
    """A checkpoint blob with its state_dict's floating tensors in float16 (``stored_dtype``
    says so; the loaders cast back to float32): half the bytes of the 20 MB budget."""
    sd = {k: v.half() if v.is_floating_point() else v for k, v in blob["state_dict"].items()}
    return {**blob, "state_dict": sd, "stored_dtype": "float16"}


def run_ship(cfg) -> None:
    """Copy the backbone (with its calibrated presence rule and the words it was trained on,
    for the Localizer's lexicon) and a float16 copy of the decoder (the repo budget is 20 MB;
    the loaders cast back to float32) to ``cfg.ship``."""
    import torch

    from perception.backbones.sim_backbone import TEXT_TABLE
    from perception.backbones.text import (
        MiniLMTextEncoder,
        canonical_phrases,
        write_feature_table,
    )

    if cfg.ship is None or not _rank0():
        return
    cfg.ship.mkdir(parents=True, exist_ok=True)
    if cfg.backbone.name != "sim":  # a frozen backbone ships as it is: the decoder alone
        _ship_decoder(cfg)
        if (cfg.out / "decoder" / "metrics.json").exists():
            shutil.copy2(cfg.out / "decoder" / "metrics.json", cfg.ship / "decoder_metrics.json")
        print(f"shipped the decoder for {cfg.backbone.name} to {cfg.ship}")
        return
    bb = torch.load(backbone_dir(cfg) / BACKBONE_FILE, weights_only=True)
    bb = with_presence(bb, _backbone_presence(backbone_dir(cfg) / "metrics.json"))
    # the words its training queries used (stored since classes: all; older files: the recipe's)
    bb.setdefault("vocabulary", recipe_vocabulary(cfg).trained_words())
    torch.save(bb, cfg.ship / BACKBONE_FILE)
    # the canonical phrases' MiniLM features: a fresh Localizer then never loads MiniLM
    phrases = canonical_phrases(bb["vocabulary"])
    write_feature_table(MiniLMTextEncoder(), phrases, cfg.ship / TEXT_TABLE)
    _ship_decoder(cfg)
    # pretrain/ may be a base run's; finetune/ and decoder/ are always this run's own
    runs = ((cfg.base or cfg.out) / "pretrain", cfg.out / "finetune", cfg.out / "decoder")
    for d in runs:
        m, name = d / "metrics.json", d.name
        if m.exists():
            shutil.copy2(m, cfg.ship / f"{name}_metrics.json")
    print(f"shipped checkpoints to {cfg.ship}")
