"""Feature cache of any registered SemanticBackbone (SAM3 ...), for decoder training.

The backbone's text-independent ``ImageFeatures`` of every scene go to ``images/scene_*.pt``
(float16; ``BackboneFeatures`` runs the backbone's own text conditioning on them per phrase);
the tensors that depend on the image size alone (``shared_feature_keys``: SAM3's position
encodings) once, to ``images/shared.pt``.
Beside them, the arrays ``cache.FeatureCache`` reads, at this backbone's resolutions, which
one probe ``condition`` call tells: token positions on its memory grid (h, w), instance labels
and world points at the centres of its pixel-embedding cells (the cells the Localizer samples,
``modeling.pixel_inputs.cell_centres``). ``meta.json`` records ``source: backbone``, the
backbone's name, its weights and the pixel-embedding channels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from perception.backbones.base import SemanticBackbone
from perception.modeling.world_pe import token_positions, unproject_depth
from perception.training.cache import MAX_OBJECTS, finish_cache, store_scene
from perception.training.data import ShardStore
from perception.training.features import image_file, shared_file

PROBE_PHRASE = "object"


def _cells(a: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """(V, H, W, ...) at the pixels nearest the centres of an (h, w) grid of cells over the
    image: the same pixels as ``cell_centres`` when H is a multiple of h; nearest-neighbour
    upsampled when the cells are finer than the pixels (SAM3's 288 cells on a 128 px view)."""
    H, W = a.shape[1:3]
    rows = np.minimum(((np.arange(hw[0]) + 0.5) * H / hw[0]).astype(int), H - 1)
    cols = np.minimum(((np.arange(hw[1]) + 0.5) * W / hw[1]).astype(int), W - 1)
    return a[:, rows][:, :, cols]


@torch.no_grad()
def build_backbone_cache(
    backbone: SemanticBackbone,
    data_root,
    out_dir,
    max_scenes: int,
    weights: str | None = None,
    progress: bool = True,
) -> Path:
    """Encode up to max_scenes scenes of ``data_root`` with ``backbone``; a complete cache
    (meta.json written last) is reused."""
    from tqdm import tqdm

    out = Path(out_dir)
    if (out / "meta.json").exists():
        return out
    (out / "images").mkdir(parents=True, exist_ok=True)
    store = ShardStore(data_root)
    first = store.scenes(0)[0]
    V, H, W = first.rgb.shape[:3]
    probe = backbone.encode_images(first.rgb)
    o = backbone.condition(probe, backbone.encode_text(PROBE_PHRASE).select(0))
    gh, gw = o.grid_hw
    ph, pw = (int(d) for d in o.pixel_embed.shape[-2:])
    n_total = min(max_scenes, sum(len(np.load(p)["seeds"]) for p in store.paths))
    mm = {
        "label2": ((n_total, V, ph, pw), np.uint8),
        "pos": ((n_total, V, gh * gw, 3), np.float32),
        "pos_valid": ((n_total, V, gh * gw), np.bool_),
        "pix_pos": ((n_total, V, ph, pw, 3), np.float16),
        "pix_valid": ((n_total, V, ph, pw), np.bool_),
        "T_world_cam": ((n_total, V, 4, 4), np.float64),
        "K": ((n_total, V, 3, 3), np.float32),
        "counts": ((n_total, V, MAX_OBJECTS), np.int32),
    }
    arrs = {
        k: np.lib.format.open_memmap(out / f"{k}.npy", "w+", dt, shape)
        for k, (shape, dt) in mm.items()
    }
    # size-only tensors (position encodings) once, when every view's copy is the same
    shared = {k: t[:1].half() for k, t in probe.tensors.items()
              if k in backbone.shared_feature_keys and bool((t == t[:1]).all())}  # fmt: skip
    torch.save(shared, shared_file(out))
    objects, i = [], 0
    bar = tqdm(total=n_total, unit="scene", disable=not progress)
    for k in range(len(store)):
        for s in store.scenes(k):
            if i >= n_total:
                break
            feats = backbone.encode_images(s.rgb)
            torch.save({"image_hw": list(feats.image_hw), "grid_hw": list(feats.grid_hw),
                        "n_views": feats.n_views,
                        "tensors": {n: t.half() for n, t in feats.tensors.items()
                                    if n not in shared}},
                       image_file(out, i))  # fmt: skip
            arrs["label2"][i] = _cells(s.mask, (ph, pw))
            depth = torch.from_numpy(s.depth_m).double()
            K, T = torch.from_numpy(s.K).double(), torch.from_numpy(s.T_world_cam)
            pos, ok = token_positions(depth[None], K[None], T[None], (gh, gw))
            arrs["pos"][i], arrs["pos_valid"][i] = pos[0].float().numpy(), ok[0].numpy()
            p_world, valid = unproject_depth(depth, K, T)
            arrs["pix_pos"][i] = _cells(p_world.numpy(), (ph, pw)).astype(np.float16)
            arrs["pix_valid"][i] = _cells(valid.numpy(), (ph, pw))
            objects.append(store_scene(arrs, i, s))
            i += 1
            bar.update(1)
        if i >= n_total:
            break
    bar.close()
    meta = {"source": "backbone", "backbone": backbone.name, "weights": weights, "scenes": i,
            "views": V, "image_hw": [H, W], "grid_hw": [gh, gw], "pixel_hw": [ph, pw],
            "d_pix": int(o.pixel_embed.shape[1]), "d_model": int(o.memory.shape[-1])}  # fmt: skip
    return finish_cache(out, arrs, objects, meta)
