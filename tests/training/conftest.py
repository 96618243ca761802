"""Synthetic datagen-format shards (no rendering): coloured boxes on a flat table seen by
top-down-ish cameras, so training-area tests stay fast and independent of sim/."""

from __future__ import annotations

import numpy as np
import pytest

CLASSES = ["ball", "bottle", "bowl", "box", "can", "cube", "mug", "plate"]
COLORS = ["black", "blue", "green", "orange", "purple", "red", "white", "yellow"]
RGB = np.array(
    [
        [15, 15, 18],
        [25, 64, 217],
        [25, 166, 38],
        [242, 128, 13],
        [128, 38, 166],
        [204, 20, 20],
        [235, 235, 230],
        [242, 217, 25],
    ],
    np.uint8,
)


def _camera(rng, H):
    """A camera 0.9 m above (0.65, 0, 0), slightly tilted, looking down (OpenCV frame)."""
    f = 0.5 * H / np.tan(np.radians(55) / 2)
    K = np.array([[f, 0, H / 2 - 0.5], [0, f, H / 2 - 0.5], [0, 0, 1]], np.float32)
    yaw = rng.uniform(-np.pi, np.pi)
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    R = R @ np.diag([1.0, -1.0, -1.0])  # z down to the table
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [0.65 + rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), 0.9]
    return K, T


def make_shard(path, n_scenes=4, n_views=4, H=64, seed=0, n_obj=(3, 6)):
    rng = np.random.default_rng(seed)
    O = 20
    out = {
        k: []
        for k in (
            "rgb",
            "depth_u16",
            "mask",
            "K",
            "T_world_cam",
            "obj_class",
            "obj_color",
            "obj_center_world",
            "obj_size_m",
            "n_objects",
        )
    }
    for _ in range(n_scenes):
        n = int(rng.integers(*n_obj))
        cls = rng.integers(0, 8, n)
        cls[1] = cls[0]  # at least one repeated class (qualifier queries)
        col = rng.integers(0, 8, n)
        centers = np.zeros((O, 3), np.float32) * np.nan
        sizes = np.zeros((O, 3), np.float32) * np.nan
        xy = []
        while len(xy) < n:
            p = rng.uniform([0.45, -0.25], [0.85, 0.25])
            if all(np.linalg.norm(p - q) > 0.11 for q in xy):
                xy.append(p)
        half = rng.uniform(0.025, 0.045, n)
        for j in range(n):
            centers[j] = [xy[j][0], xy[j][1], half[j]]
            sizes[j] = [2 * half[j]] * 3
        rgbs, deps, masks, Ks, Ts = [], [], [], [], []
        for _v in range(n_views):
            K, T = _camera(rng, H)
            u, v = np.meshgrid(np.arange(H), np.arange(H))
            rays = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(K).T
            d_world = rays @ T[:3, :3].T
            t = -T[2, 3] / d_world[..., 2]  # ray hits the table z = 0
            hit = T[:3, 3] + d_world * t[..., None]
            rgb = np.full((H, H, 3), [140, 107, 76], np.uint8)
            mask = np.zeros((H, H), np.uint8)
            z = np.full((H, H), T[2, 3])
            for j in range(n):  # boxes as flat squares at their top height
                tt = -(T[2, 3] - 2 * half[j]) / d_world[..., 2]
                top = T[:3, 3] + d_world * tt[..., None]
                inside = np.all(np.abs(top[..., :2] - xy[j]) < half[j], -1)
                rgb[inside], mask[inside], z[inside] = RGB[col[j]], j + 1, T[2, 3] - 2 * half[j]
            del hit
            rgbs.append(rgb)
            deps.append(np.round(z / 1e-4).astype(np.uint16))
            masks.append(mask)
            Ks.append(K)
            Ts.append(T)
        oc = np.full(O, -1, np.int16)
        ok = np.full(O, -1, np.int16)
        oc[:n], ok[:n] = cls, col
        for k, val in (
            ("rgb", rgbs),
            ("depth_u16", deps),
            ("mask", masks),
            ("K", Ks),
            ("T_world_cam", Ts),
        ):
            out[k].append(np.stack(val))
        out["obj_class"].append(oc)
        out["obj_color"].append(ok)
        out["obj_center_world"].append(centers)
        out["obj_size_m"].append(sizes)
        out["n_objects"].append(np.int32(n))
    arrays = {k: np.stack(v) for k, v in out.items()}
    np.savez_compressed(
        path,
        **arrays,
        seeds=np.arange(n_scenes) + seed,
        classes=np.array(CLASSES),
        colors=np.array(COLORS),
        depth_scale_m=np.float64(1e-4),
        format_version=np.int32(1),
    )
    return path


@pytest.fixture(scope="session")
def synth_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    make_shard(root / "shard_00000.npz", n_scenes=4, seed=0)
    make_shard(root / "shard_00001.npz", n_scenes=3, seed=10)
    return root


@pytest.fixture(scope="session")
def synth_data_8views(tmp_path_factory):
    """Scenes with 8 views, as datagen writes them: 4 rig views and 4 free viewpoints."""
    root = tmp_path_factory.mktemp("synth8")
    make_shard(root / "shard_00000.npz", n_scenes=6, n_views=8, seed=3)
    return root


class _StubText:
    """A deterministic stand-in for MiniLM (TextFeatures of one random token pair per text)."""

    def encode(self, texts):
        import torch

        from perception.backbones.base import TextFeatures

        texts = (texts,) if isinstance(texts, str) else tuple(texts)
        toks = []
        for t in texts:
            g = torch.Generator().manual_seed(sum(map(ord, t)))
            toks.append(torch.randn(1, 2, 384, generator=g))
        tok = torch.cat(toks)
        pooled = torch.nn.functional.normalize(tok.mean(1), dim=-1)
        return TextFeatures(texts, tok, torch.zeros(len(texts), 2, dtype=torch.bool), pooled)


@pytest.fixture
def small_backbone():
    """A factory of small random-weight SimBackbones with a stub text encoder."""
    from perception.backbones.sim_backbone import SimBackbone, SimBackboneConfig

    def make(seed: int = 0):
        cfg = SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16)
        return SimBackbone(config=cfg, text_encoder=_StubText(), seed=seed)

    return make
