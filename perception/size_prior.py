"""A size prior for the class competition: geometry tells a glass from a mug where pixels cannot.

At 128 px a tumbler and a mug, a tea caddy and a soda can, a sponge and a box look alike to
the backbone, but their 3D instances differ in height and footprint. Per class, a diagonal
Gaussian over the log of an instance's measured extent (height, then the larger and the
smaller horizontal extent) is fitted on training scenes through the Localizer's own
instances (``benchmarks/fit_size_prior.py``), and the competition adds ``weight`` times its
log-likelihood to each class's score (``adjust``). An instance larger than its class allows
(a size feature more than ``max_z`` standard deviations above the class mean: a glass asked
for as a bowl, two touching objects merged) is no instance of it at all (``too_large``); the
gate is one-sided because a partly seen object measures small, never large. Pure numpy.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

MIN_EXTENT_M = 0.005  # extents below this (a sliver of points) count as this
FLOOR = -8.0  # the lowest log-likelihood counted: a badly measured instance costs at most this
MIN_SAMPLES = 8  # instances a class needs for its own Gaussian


def size_features(extent_m: np.ndarray) -> np.ndarray:
    """extent_m (3,) world-frame extent [m] (x, y, z; z up) -> (3,) log [log m] of height,
    larger and smaller horizontal extent (invariant to the object's yaw)."""
    e = np.maximum(np.asarray(extent_m, float), MIN_EXTENT_M)
    lo, hi = sorted(e[:2])
    return np.log([e[2], hi, lo])


@dataclass(frozen=True)
class SizePrior:
    """mean / std: class -> (3,) of ``size_features`` [log m]; weight: the log-likelihood's
    factor added to the competition's class scores (probabilities in [0, 1]); max_z: the
    largest excess of a size feature over its class mean, in standard deviations, an instance
    of the class may have (inf: no gate)."""

    mean: Mapping[str, tuple[float, float, float]]
    std: Mapping[str, tuple[float, float, float]]
    weight: float
    max_z: float = math.inf

    def __post_init__(self) -> None:
        if set(self.mean) != set(self.std):
            raise ValueError("size prior: mean and std name different classes")
        if self.weight < 0 or any(min(s) <= 0 for s in self.std.values()):
            raise ValueError("size prior: weight >= 0 and every std > 0")
        if not self.max_z > 0:
            raise ValueError(f"size prior: max_z must be > 0 (inf: no gate), got {self.max_z}")

    def log_likelihood(self, extent_m: np.ndarray, cls: str) -> float:
        """The class's log density of the instance's size features, at least ``FLOOR``."""
        x = size_features(extent_m)
        mu, sd = np.asarray(self.mean[cls]), np.asarray(self.std[cls])
        ll = -0.5 * float((((x - mu) / sd) ** 2).sum()) - float(np.log(sd).sum())
        return max(ll, FLOOR)

    def excess(self, extent_m: np.ndarray, cls: str) -> float:
        """How far the instance's largest size feature lies above the class's mean, in
        standard deviations (negative: below it); -inf for a class without a fitted size."""
        if cls not in self.mean:
            return -math.inf
        z = (size_features(extent_m) - np.asarray(self.mean[cls])) / np.asarray(self.std[cls])
        return float(z.max())

    def too_large(self, extent_m: np.ndarray, cls: str) -> bool:
        """True when the instance's ``excess`` over the class is more than ``max_z``; False
        for a class without a fitted size, and always without a gate (max_z inf)."""
        return not math.isinf(self.max_z) and self.excess(extent_m, cls) > self.max_z

    def adjust(self, scores: Mapping[str, float], extent_m: np.ndarray) -> dict[str, float]:
        """Class scores plus weight x the log-likelihood relative to the best class's (so the
        best-fitting class keeps its score); unchanged when a class has no fitted size."""
        if not self.weight or any(c not in self.mean for c in scores):
            return dict(scores)
        ll = {c: self.log_likelihood(extent_m, c) for c in scores}
        best = max(ll.values())
        return {c: s + self.weight * (ll[c] - best) for c, s in scores.items()}

    def to_dict(self) -> dict:
        return {
            "mean": {c: list(v) for c, v in self.mean.items()},
            "std": {c: list(v) for c, v in self.std.items()},
            "weight": self.weight,
            "max_z": self.max_z,
        }

    @classmethod
    def from_dict(cls, blob: Mapping) -> SizePrior:
        return cls(
            mean={c: tuple(float(x) for x in v) for c, v in blob["mean"].items()},
            std={c: tuple(float(x) for x in v) for c, v in blob["std"].items()},
            weight=float(blob["weight"]),
            max_z=float(blob.get("max_z", math.inf)),  # checkpoints before the gate: none
        )


def fit_size_prior(
    samples: Iterable[tuple[np.ndarray, str]],
    weight: float,
    min_std: float = 0.05,
    max_z: float = math.inf,
) -> SizePrior:
    """samples: (extent_m (3,), true class) of matched instances -> per class the mean and
    std (at least min_std, in log units: 5%) of their size features; classes with fewer than
    ``MIN_SAMPLES`` are left out (then ``adjust`` leaves every score as it is)."""
    by_class: dict[str, list[np.ndarray]] = {}
    for extent, c in samples:
        by_class.setdefault(c, []).append(size_features(extent))
    mean, std = {}, {}
    for c, xs in sorted(by_class.items()):
        if len(xs) >= MIN_SAMPLES:
            X = np.stack(xs)
            mean[c] = tuple(float(v) for v in X.mean(0))
            std[c] = tuple(float(v) for v in np.maximum(X.std(0), min_std))
    return SizePrior(mean=mean, std=std, weight=float(weight), max_z=float(max_z))
