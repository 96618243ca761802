"""Frozen-backbone feature cache for decoder training and evaluation.

The sim backbone's text conditioning is FiLM on top of text-independent image features, so the
cache holds the pre-FiLM image features of every view (``SimBackboneNet.encode``: f8 at stride 8,
d2 at stride 2, float16), and each (view, query) is conditioned on the fly with the frozen
``condition`` (one 3x3 conv and 1x1 convs, cheap). Beside them, what decoder training needs per
scene, at mask resolution: instance labels, token positions (world frame) and their validity.

Folder layout (S scenes, V views; memory-mapped .npy):
  f8.npy (S, V, w8, h/8, w/8) f16; d2.npy (S, V, w2, h/2, w/2) f16; label2.npy (S, V, h/2, w/2)
  u8 (instance labels at stride 2, sampled at block centres); pos.npy (S, V, L, 3) f32 [m];
  pos_valid.npy (S, V, L) bool; pix_pos.npy (S, V, h/2, w/2, 3) f16 [m] world points at the
  label2 pixels, pix_valid.npy (S, V, h/2, w/2) bool; T_world_cam.npy (S, V, 4, 4) f64;
  K.npy (S, V, 3, 3) f32;
  counts.npy (S, V, O_max) int32 (full-resolution instance pixels per view);
  objects.json (per scene: cls, color, center_m, size_m, seed); meta.json (backbone path, shapes).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from perception.backbones.sim_backbone import SimBackboneConfig, SimBackboneNet
from perception.modeling.world_pe import token_positions, unproject_depth
from perception.training.data import MIN_VISIBLE_PX, ShardStore, instance_pixel_counts
from perception.training.queries import SceneObjects

MAX_OBJECTS = 20


def load_backbone_net(path: str | Path, train_mode: bool = False):
    """SimBackboneNet from a ``save_checkpoint`` file, channels_last; eval mode and frozen, or
    (train_mode) trainable for further training."""

    blob = torch.load(Path(path), map_location="cpu", weights_only=True)
    cfg = SimBackboneConfig(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in blob["config"].items()}
    )
    net = SimBackboneNet(cfg)
    net.load_state_dict(blob["state_dict"])
    if train_mode:
        net.train().requires_grad_(True)
    else:
        net.eval().requires_grad_(False)
    return net.to(memory_format=torch.channels_last)


@torch.no_grad()
def build_cache(
    backbone_path, data_root, out_dir, max_scenes: int, progress: bool = True, batch_views: int = 32
) -> Path:
    """Encode up to max_scenes scenes of ``data_root``; a complete cache is reused."""
    from tqdm import tqdm

    out = Path(out_dir)
    if (out / "meta.json").exists():
        return out
    out.mkdir(parents=True, exist_ok=True)
    net = load_backbone_net(backbone_path)
    store = ShardStore(data_root)
    first = store.scenes(0)[0]
    V, H, W = first.rgb.shape[:3]
    n_total = min(max_scenes, sum(len(np.load(p)["seeds"]) for p in store.paths))
    w8, w2 = net.cfg.widths[3], net.cfg.widths[1]
    gh, gw = H // 8, W // 8
    mm = {
        "f8": ((n_total, V, w8, gh, gw), np.float16),
        "d2": ((n_total, V, w2, H // 2, W // 2), np.float16),
        "label2": ((n_total, V, H // 2, W // 2), np.uint8),
        "pos": ((n_total, V, gh * gw, 3), np.float32),
        "pos_valid": ((n_total, V, gh * gw), np.bool_),
        "pix_pos": ((n_total, V, H // 2, W // 2, 3), np.float16),
        "pix_valid": ((n_total, V, H // 2, W // 2), np.bool_),
        "T_world_cam": ((n_total, V, 4, 4), np.float64),
        "K": ((n_total, V, 3, 3), np.float32),
        "counts": ((n_total, V, MAX_OBJECTS), np.int32),
    }
    arrs = {
        k: np.lib.format.open_memmap(out / f"{k}.npy", "w+", dt, shape)
        for k, (shape, dt) in mm.items()
    }
    objects = []
    bar = tqdm(total=n_total, unit="scene", disable=not progress)
    i = 0
    for k in range(len(store)):
        for s in store.scenes(k):
            if i >= n_total:
                break
            x = torch.from_numpy(s.rgb).permute(0, 3, 1, 2).float().div_(255.0)
            f = net.encode(x)
            arrs["f8"][i] = f["f8"].half().numpy()
            arrs["d2"][i] = f["d2"].half().numpy()
            arrs["label2"][i] = s.mask[:, 1::2, 1::2]
            pos, ok = token_positions(
                torch.from_numpy(s.depth_m).double()[None],
                torch.from_numpy(s.K).double()[None],
                torch.from_numpy(s.T_world_cam)[None],
                (gh, gw),
            )
            arrs["pos"][i], arrs["pos_valid"][i] = pos[0].float().numpy(), ok[0].numpy()
            pw, pv = unproject_depth(
                torch.from_numpy(s.depth_m).double(),
                torch.from_numpy(s.K).double(),
                torch.from_numpy(s.T_world_cam),
            )
            arrs["pix_pos"][i] = pw[:, 1::2, 1::2].half().numpy()
            arrs["pix_valid"][i] = pv[:, 1::2, 1::2].numpy()
            objects.append(store_scene(arrs, i, s))
            i += 1
            bar.update(1)
        if i >= n_total:
            break
    bar.close()
    meta = {"backbone": str(backbone_path), "scenes": i, "views": V, "image_hw": [H, W]}
    return finish_cache(out, arrs, objects, meta)


def store_scene(arrs: dict, i: int, s) -> dict:
    """Write scene s's poses, intrinsics and instance pixel counts into row i of a cache's
    arrays; its objects' record for objects.json."""
    arrs["T_world_cam"][i], arrs["K"][i] = s.T_world_cam, s.K
    c = instance_pixel_counts(s.mask, len(s.objects.cls))
    arrs["counts"][i, :, : c.shape[1]] = c
    o = s.objects
    return {"cls": list(o.cls), "color": list(o.color), "center_m": o.center_m.tolist(),
            "size_m": o.size_m.tolist(), "seed": s.seed}  # fmt: skip


def finish_cache(out: Path, arrs: dict, objects: list, meta: dict) -> Path:
    """Flush the arrays, then objects.json and meta.json (written last: the cache is complete)."""
    for a in arrs.values():
        a.flush()
    (out / "objects.json").write_text(json.dumps(objects))
    (out / "meta.json").write_text(json.dumps(meta))
    return out


class FeatureCache:
    """Read side of a cache folder (memory-mapped): the sim backbone's (``build_cache``) or
    another backbone's (``backbone_cache.build_backbone_cache``: no f8 / d2; label2, pix_pos
    and pix_valid at that backbone's pixel-embedding cells)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        if not (self.root / "meta.json").exists():
            raise FileNotFoundError(f"{self.root} is not a complete feature cache (no meta.json)")
        self.meta = json.loads((self.root / "meta.json").read_text())
        names = (
            "f8",
            "d2",
            "label2",
            "pos",
            "pos_valid",
            "T_world_cam",
            "K",
            "counts",
            "pix_pos",
            "pix_valid",
        )
        # f8 / d2 (the sim backbone's image features) are absent from a backbone cache
        self.a = {
            k: np.load(self.root / f"{k}.npy", mmap_mode="r")
            for k in names
            if k not in ("f8", "d2") or (self.root / f"{k}.npy").exists()
        }
        self.objects_raw = json.loads((self.root / "objects.json").read_text())
        self.n_scenes = int(self.meta["scenes"])
        self.n_views = int(self.meta["views"])

    def objects(self, s: int, views) -> SceneObjects:
        o = self.objects_raw[s]
        n = len(o["cls"])
        counts = self.a["counts"][s][list(views), :n]
        return SceneObjects(
            tuple(o["cls"]),
            tuple(o["color"]),
            np.asarray(o["center_m"]),
            np.asarray(o["size_m"]),
            counts.max(axis=0) >= MIN_VISIBLE_PX,
        )
