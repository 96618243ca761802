"""Procedural textures, generated deterministically, cached per process and on disk.

Generating the table texture takes 0.4 s (a wide blur and 10,000 anti-aliased discs), paid by
every fresh process before its first render. The PNG bytes are therefore also kept in a cache
folder (``$TRIANGULANG_CACHE``, else ``$XDG_CACHE_HOME/triangulang``, else
``~/.cache/triangulang``), keyed by the texture's parameters and the OpenCV and numpy versions
that make it, so that a cached file is byte for byte what generation would give. A missing,
unreadable or unwritable cache only costs the generation.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np

_TEXTURE_VERSION = 1  # bump when speckle's recipe changes


def cache_dir() -> Path:
    """Where generated textures are kept between processes."""
    if os.environ.get("TRIANGULANG_CACHE"):
        return Path(os.environ["TRIANGULANG_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "triangulang"


@lru_cache(maxsize=4)
def speckle_png(
    seed: int = 0, size: int = 1024, tint: tuple[float, float, float] = (0.55, 0.42, 0.30)
) -> bytes:
    """The table texture's PNG bytes (``make_speckle_png``), from the disk cache when there."""
    import cv2

    key = repr((_TEXTURE_VERSION, seed, size, tuple(tint), cv2.__version__, np.__version__))
    path = cache_dir() / f"speckle-{hashlib.sha256(key.encode()).hexdigest()[:20]}.png"
    try:
        return path.read_bytes()
    except OSError:
        pass
    png = make_speckle_png(seed, size, tint)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, delete=False) as f:
            f.write(png)
        os.replace(f.name, path)  # atomic: a reader never sees half a file
    except OSError:
        pass
    return png


def make_speckle_png(
    seed: int = 0, size: int = 1024, tint: tuple[float, float, float] = (0.55, 0.42, 0.30)
) -> bytes:
    """PNG bytes of the table texture: 1 m x 1 m when mapped with texuniform and texrepeat 1 1.

    Luminance-only speckle (feature matchers see grey levels) tinted with the table colour, so
    the table adds no hue that a colour word could match: a mottled ground (blur sigma 4 cm)
    plus 10,000 discs of radius 0.5-2.5 cm with grey levels 40-220 (never pure black or white,
    so black and white objects stay distinct). Non-repeating, so matches are unambiguous.
    """
    import cv2

    rng = np.random.default_rng(seed)
    ground = cv2.GaussianBlur(rng.standard_normal((size, size)).astype(np.float32), (0, 0), 40)
    img = ((ground / ground.std() * 35) + 128).clip(0, 255).astype(np.uint8)
    centers = rng.integers(0, size, (10000, 2))
    greys = rng.integers(40, 221, 10000)
    radii = rng.integers(5, 26, 10000)
    for (x, y), g, r in zip(centers, greys, radii, strict=True):
        cv2.circle(img, (int(x), int(y)), int(r), int(g), -1, cv2.LINE_AA)
    rgb = img[..., None].astype(np.float32) * (np.asarray(tint, np.float32) / 0.5)
    return cv2.imencode(".png", rgb.clip(0, 255).astype(np.uint8)[..., ::-1])[1].tobytes()
