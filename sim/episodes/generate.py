"""Random benchmark episodes on held-out scenes, with their ground-truth answers.

Episode i has command type ``types[i % len(types)]`` (plain, colour, qualifier, relation,
absent) and draws scenes of ``scenes/tabletop_random.yaml`` with seeds ``seed + 64 i + a``
(a = 0, 1, ... until the scene allows a command of that type). The default seed range starts at
``HELD_OUT_SEED``, disjoint from the perception training data (datagen seeds 0.. for train and
1,000,000.. for val; see perception/training/configs/sim.yaml).

Commands come from ``perception.training.queries.sample_query`` (the GT-aware generator of the
training code: qualifiers and relations are checked on the true centres with margins wider than
the selection's tie margins, so the expected object is unambiguous), wrapped in a verb and
optional politeness. Each is cross-checked with ``sim.episodes.grounding`` (the oracle): a
command whose ground-truth grounding disagrees is skipped.
"""

from __future__ import annotations

import warnings

import numpy as np

from perception.language.parse import NotUnderstood
from perception.training.queries import SceneObjects, sample_query
from perception.training.vocab import load_vocabulary as load_query_vocab
from sim.episodes.grounding import ground, understand_command, visible_objects
from sim.episodes.spec import EpisodeSpec
from sim.world import World

HELD_OUT_SEED = 2_000_000
TRAIN_VAL_SEED_RANGES = ((0, 100_000), (1_000_000, 1_100_000))  # datagen seeds of issue 5
TYPES = ("plain", "colour", "qualifier", "relation", "absent")
_KIND = {
    "plain": "class",
    "colour": "color_class",
    "qualifier": "qualifier",
    "relation": "relation",
    "absent": "absent",
}
TEMPLATES = (
    "pick up the {p}",
    "grab the {p}",
    "could you pick up the {p}, please",
    "please fetch the {p}",
    "take the {p}",
    "lift the {p}",
)
SEEDS_PER_EPISODE = 64
RANDOM_SCENE = "tabletop_random.yaml"


def _scene_objects(world, masks: dict, id_to_name: dict):
    states = world.object_states()
    vis = visible_objects(masks, id_to_name)
    return (
        states,
        vis,
        SceneObjects(
            tuple(s.cls for s in states),
            tuple(s.color for s in states),
            np.array([s.center_world for s in states]).reshape(-1, 3),
            np.array([s.aabb_max_world - s.aabb_min_world for s in states]).reshape(-1, 3),
            np.array([s.name in vis for s in states], bool),
        ),
    )


def check_seed_range(seed: int, n: int) -> None:
    hi = seed + SEEDS_PER_EPISODE * n
    for lo_t, hi_t in TRAIN_VAL_SEED_RANGES:
        if seed < hi_t and lo_t < hi:
            warnings.warn(
                f"episode scene seeds [{seed}, {hi}) overlap the perception data seeds "
                f"[{lo_t}, {hi_t}): these scenes are not held out (default --seed {HELD_OUT_SEED})",
                stacklevel=2,
            )


def generate_episodes(n: int, seed: int = HELD_OUT_SEED, types=TYPES, phrasing: str = "train"):
    """n EpisodeSpecs (explicit objects on the default scene) with expected objects."""
    from importlib import resources

    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    bad = [t for t in types if t not in TYPES]
    if bad:
        raise ValueError(f"unknown command types {bad}; allowed: {list(TYPES)}")
    check_seed_range(seed, n)
    vocab = load_query_vocab()
    scene = str(resources.files("scenes") / RANDOM_SCENE)
    out = []
    for i in range(n):
        ctype = types[i % len(types)]
        rng = np.random.default_rng([seed, i])
        spec = None
        for a in range(SEEDS_PER_EPISODE):
            s = seed + SEEDS_PER_EPISODE * i + a
            with World(scene, seed=s) as world:
                sc = world.capture_with_masks(world.fixed_camera_names)
                states, vis, objs = _scene_objects(world, sc.masks, sc.id_to_name)
                q = sample_query(objs, vocab, phrasing, rng, kind=_KIND[ctype])
                if q is None:
                    continue
                cmd = str(rng.choice(TEMPLATES)).format(p=q.text)
                try:
                    parsed = understand_command(cmd)
                except NotUnderstood:
                    continue  # not a command the grammar reads: not a clean episode
                if parsed.target.surface != q.target_phrase:
                    continue  # a verb or politeness word ate part of the phrase
                expect = None if q.primary is None else states[q.primary].name
                g = ground(parsed, states, vis)
                if g.name != expect or g.status != ("found" if expect else "not_found"):
                    continue  # the oracle reads this command differently: not a clean episode
                spec = EpisodeSpec(
                    f"r{seed}-{i:04d}-{ctype}",
                    cmd,
                    expect,
                    None,
                    tuple(world.objects),
                    None,
                    None,
                    ctype,
                    f"random:{s}",
                )
                break
        if spec is None:
            raise RuntimeError(
                f"no {ctype} command found in {SEEDS_PER_EPISODE} scenes for episode {i}"
            )
        out.append(spec)
    return tuple(out)


def write_episodes(path, specs) -> None:
    """Write specs as an episode file (loadable with sim.episodes.spec.load_episodes)."""
    import yaml

    with open(path, "w") as f:
        yaml.safe_dump({"episodes": [s.to_dict() for s in specs]}, f, sort_keys=False, width=120)
