"""Episode files: YAML schema, validation and loading.

Schema (``episodes: [...]``, one mapping per episode; an optional top-level ``scenes:`` mapping
holds scenes that episodes share through YAML anchors, e.g. ``scene: *cup_plate``)::

    - id: two-mugs-left                 # unique, [A-Za-z0-9_.+-]+
      scene:                            # optional; default: the default scene as is
        base: tabletop.yaml             # optional scene file (relative to this file, else the
                                        # packaged scenes/); default scenes/tabletop.yaml
        objects: [{name, class, color, xy: [x, y], yaw_deg?, size?}]  # optional, replaces the
                                        # base scene's objects (xy [m] in the base frame)
        seed: 7                         # optional: the seed of a base scene that samples objects
        shift: {axes: [lighting, camera], seed: 3000001}  # optional: the scene-level shift
                                        # axes redrawn with this seed (sim/shift.py)
      command: "pick up the red mug on the left"
      expect: mug_a                     # the commanded object, or null (absent target)
      # a place episode: expect: {object: cube_a, place: {relation: in, reference: bowl_a}}
      # (relations: in / on / left_of / right_of / in_front_of / behind / next_to)
      expect_failure: ambiguous         # optional (with expect: null): the right outcome is this
                                        # failure code instead of not_found; with a place
                                        # expectation: does_not_fit / place_occupied /
                                        # place_unreachable (the object and place are named)
      type: qualifier                   # optional command type for summaries (else inferred)

Success: with ``expect`` set, that object is lifted and held (a place episode: then rests in /
on / beside the reference, upright where its class stands, nothing else moved more than 2 cm;
sim/episodes/place_score.py); with ``expect: null`` the episode
must end with ``expect_failure`` (default ``not_found``) and no grasp. Every error names the file,
the episode and the field (``EpisodeSpecError``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from perception.language.parse import NotUnderstood
from sim.episodes.grounding import understand_command
from sim.scene import SceneError
from sim.scene_yaml import load_scene, parse_objects
from sim.shift import ShiftError, parse_axes, shift_scene

FAILURES = (
    "not_understood", "not_found", "ambiguous", "unreachable", "unsafe", "grasp_failed",
    "wrong_object", "blocked", "does_not_fit", "place_occupied", "place_unreachable",
    "place_failed",
)  # fmt: skip
COMMAND_TYPES = (
    "plain", "colour", "qualifier", "relation", "absent", "ambiguous", "refused", "place",
)  # fmt: skip
# How an episode file may name a place relation -> the parser's relation kind.
PLACE_RELATION_NAMES = {
    "in": "inside", "into": "inside", "inside": "inside", "on": "on_top_of",
    "onto": "on_top_of", "on_top_of": "on_top_of", "left_of": "left_of", "right_of": "right_of",
    "in_front_of": "in_front_of", "behind": "behind", "near": "near", "next_to": "near",
    "beside": "near",
}  # fmt: skip
_ID_RE = re.compile(r"^[A-Za-z0-9_.+\-]+$")
_KEYS = {"id", "scene", "command", "expect", "expect_failure", "type"}
_SCENE_KEYS = {"base", "objects", "seed", "shift"}


class EpisodeSpecError(ValueError):
    """A bad episode file: ``source``, ``episode`` (id or index) and ``field`` say where."""

    def __init__(self, source: str, episode: str, field_name: str, message: str) -> None:
        self.source, self.episode, self.field = source, episode, field_name
        super().__init__(f"{source}: episode {episode}: {field_name}: {message}")


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode. scene_base: a scene file path (None = the default scene); objects: the
    objects replacing the base's (None = keep them); seed: World seed for sampling bases;
    expect: commanded object name or None (absent); expect_failure: the failure code that
    counts as success when expect is None (None = not_found); command_type: one of
    COMMAND_TYPES or None (inferred from the command by ``infer_command_type``)."""

    id: str
    command: str
    expect: str | None
    scene_base: str | None = None
    objects: tuple | None = None
    seed: int | None = None
    expect_failure: str | None = None
    command_type: str | None = None
    source: str = field(default="<episodes>", compare=False)
    shift: tuple[str, ...] = ()
    shift_seed: int = 0
    place_relation: str | None = None  # a place episode: the relation kind (parser's names)
    place_reference: str | None = None  # ... and the object it is relative to

    def scene_config(self):
        """The validated SceneConfig (sampled objects still to draw with ``seed``), its
        scene-level shift axes applied."""

        cfg = load_scene(self.scene_base)
        cfg = cfg if self.objects is None else cfg.with_objects(tuple(self.objects))
        return shift_scene(cfg, self.shift, self.shift_seed) if self.shift else cfg

    @property
    def expected_failure(self) -> str | None:
        """The failure that is the right outcome: a place refusal of a named object and place,
        else for expect: null expect_failure or not_found; None when a success is expected."""
        if self.expect is not None:
            return self.expect_failure  # None, or a place refusal
        return self.expect_failure or "not_found"

    def to_dict(self) -> dict:
        """The YAML mapping of this episode (round-trips through ``parse_episodes``)."""
        scene: dict = {}
        if self.scene_base is not None:
            scene["base"] = str(self.scene_base)
        if self.objects is not None:
            scene["objects"] = [object_dict(o) for o in self.objects]
        if self.seed is not None:
            scene["seed"] = int(self.seed)
        if self.shift:
            scene["shift"] = {"axes": list(self.shift), "seed": int(self.shift_seed)}
        d: dict = {"id": self.id}
        if scene:
            d["scene"] = scene
        expect: object = self.expect
        if self.place_relation is not None:
            place = {"relation": self.place_relation, "reference": self.place_reference}
            expect = {"object": self.expect, "place": place}
        d.update(command=self.command, expect=expect)
        if self.expect_failure is not None:
            d["expect_failure"] = self.expect_failure
        if self.command_type is not None:
            d["type"] = self.command_type
        return d


def object_dict(o) -> dict:
    """The YAML mapping of one ObjectSpec (optional fields only when set)."""
    d = {
        "name": o.name,
        "class": o.cls,
        "color": o.color,
        "xy": [float(v) for v in o.xy],
        "yaw_deg": float(o.yaw_deg),
        "size": float(o.size),
    }
    if o.rgb is not None:
        d["rgb"] = [float(v) for v in o.rgb]
    if o.finish != "matte":
        d["finish"] = o.finish
    if o.pattern != "plain":
        d["pattern"] = o.pattern
    if o.on is not None:
        d["on"] = o.on
    if o.shape:
        d["shape"] = {k: float(v) for k, v in o.shape}
    return d


def _parse_shift(v, err) -> tuple[tuple[str, ...], int]:
    if not isinstance(v, dict) or set(v) - {"axes", "seed"} or "axes" not in v:
        raise err("scene.shift", "must be a mapping {axes: [...], seed: N}")
    axes = v["axes"]
    if not isinstance(axes, list):
        raise err("scene.shift.axes", f"must be a list of axes, got {axes!r}")
    try:
        axes = parse_axes(axes)
    except ShiftError as e:
        raise err("scene.shift.axes", str(e)) from e
    seed = v.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise err("scene.shift.seed", f"must be an integer >= 0, got {seed!r}")
    return axes, seed


def _parse_place(expect: dict, err) -> tuple[str, str, str]:
    """(object, relation kind, reference) of a place expectation."""
    if set(expect) != {"object", "place"}:
        raise err("expect", "a place expectation is {object: NAME, place: {relation, reference}}")
    obj, place = expect["object"], expect["place"]
    if not isinstance(obj, str):
        raise err("expect.object", f"must be an object name, got {obj!r}")
    if not isinstance(place, dict) or set(place) != {"relation", "reference"}:
        raise err("expect.place", "must be {relation: in|on|left_of|..., reference: NAME}")
    rel, ref = place["relation"], place["reference"]
    rel = "on" if rel is True else rel  # YAML 1.1 reads a bare `on` as true
    if not isinstance(rel, str) or rel not in PLACE_RELATION_NAMES:
        raise err("expect.place.relation",
                  f"{rel!r} unknown; allowed: {sorted(PLACE_RELATION_NAMES)}")  # fmt: skip
    if not isinstance(ref, str) or ref == obj:
        raise err("expect.place.reference", f"must name another object, got {ref!r}")
    return obj, PLACE_RELATION_NAMES[rel], ref


def infer_command_type(command: str, expect: str | None, expect_failure: str | None = None):
    """plain / colour / qualifier / relation / absent / ambiguous / refused from the parse."""

    if expect is None:
        if expect_failure == "not_understood":
            return "refused"
        return "ambiguous" if expect_failure == "ambiguous" else "absent"
    try:
        q = understand_command(command)
    except NotUnderstood:
        return "plain"
    if q.place is not None:
        return "place"
    if q.relation is not None:
        return "relation"
    if q.target.rank is not None:
        return "qualifier"
    return "colour" if q.target.colour is not None else "plain"


def _objects_yaml() -> dict:
    import yaml

    return yaml.safe_load(resources.files("scenes").joinpath("objects.yaml").read_text())


def _resolve_base(base: str, src: Path) -> str:
    p = Path(base)
    for cand in (
        p if p.is_absolute() else src.parent / p,
        Path(str(resources.files("scenes"))) / p,
    ):
        if cand.is_file():
            return str(cand)
    return str(p if p.is_absolute() else src.parent / p)


def parse_episodes(doc, source: str = "<episodes>", base_dir: Path | None = None):
    """Validated EpisodeSpecs from a parsed document ``{"episodes": [...]}``."""

    src = Path(base_dir or ".") / "_"
    if not isinstance(doc, dict) or "episodes" not in doc:
        raise EpisodeSpecError(
            source, "-", "episodes", "the file needs a top-level 'episodes' list"
        )
    extra = set(doc) - {"episodes", "scenes"}  # scenes: YAML anchors the episodes share
    if extra:
        raise EpisodeSpecError(
            source, "-", sorted(extra)[0], "unknown top-level key; allowed: episodes, scenes"
        )
    items = doc["episodes"]
    if not isinstance(items, list) or not items:
        raise EpisodeSpecError(source, "-", "episodes", "must be a non-empty list")
    out: list[EpisodeSpec] = []
    seen: dict[str, int] = {}
    for i, d in enumerate(items):
        where = f"#{i}"
        if not isinstance(d, dict):
            raise EpisodeSpecError(source, where, f"episodes[{i}]", "must be a mapping")
        eid = d.get("id")
        if not isinstance(eid, str) or not _ID_RE.match(eid):
            raise EpisodeSpecError(
                source, where, "id", f"{eid!r} must be a string of [A-Za-z0-9_.+-]"
            )
        where = repr(eid)

        def err(field_name: str, msg: str, _w=where) -> EpisodeSpecError:
            return EpisodeSpecError(source, _w, field_name, msg)

        if eid in seen:
            raise err("id", f"duplicate (also episode #{seen[eid]})")
        seen[eid] = i
        unknown = set(d) - _KEYS
        if unknown:
            raise err(sorted(unknown)[0], f"unknown key; allowed: {sorted(_KEYS)}")
        cmd = d.get("command")
        if not isinstance(cmd, str) or not cmd.strip():
            raise err("command", f"must be a non-empty string, got {cmd!r}")
        if "expect" not in d:
            raise err("expect", "required (an object name, or null for an absent target)")
        expect = d["expect"]
        place_rel = place_ref = None
        if isinstance(expect, dict):
            expect, place_rel, place_ref = _parse_place(expect, err)
        if expect is not None and not isinstance(expect, str):
            raise err("expect", f"must be an object name or null, got {expect!r}")
        ef = d.get("expect_failure")
        if ef is not None and ef not in FAILURES:
            raise err("expect_failure", f"{ef!r} unknown; allowed: {list(FAILURES)}")
        place_failure = ef in ("does_not_fit", "place_occupied", "place_unreachable")
        if ef is not None and expect is not None and not (place_failure and place_rel):
            raise err(
                "expect_failure", "only with expect: null (an object is expected to be picked), "
                "or a place refusal (does_not_fit, place_occupied, place_unreachable) with a "
                "place expectation",
            )  # fmt: skip
        ctype = d.get("type")
        if ctype is not None and ctype not in COMMAND_TYPES:
            raise err("type", f"{ctype!r} unknown; allowed: {list(COMMAND_TYPES)}")
        scene = d.get("scene") or {}
        if not isinstance(scene, dict):
            raise err("scene", "must be a mapping with base / objects / seed")
        bad = set(scene) - _SCENE_KEYS
        if bad:
            raise err(f"scene.{sorted(bad)[0]}", f"unknown key; allowed: {sorted(_SCENE_KEYS)}")
        base = scene.get("base")
        if base is not None and not isinstance(base, str):
            raise err("scene.base", f"must be a scene file name, got {base!r}")
        seed = scene.get("seed")
        if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
            raise err("scene.seed", f"must be an integer >= 0, got {seed!r}")
        objects = None
        base_path = _resolve_base(base, src) if base is not None else None
        axes, shift_seed = _parse_shift(scene["shift"], err) if "shift" in scene else ((), 0)
        try:
            if "objects" in scene:
                objects = parse_objects(scene["objects"], source, f"episode {eid}: scene.objects")
            spec = EpisodeSpec(eid, cmd, expect, base_path, objects, seed, ef, ctype, source,
                               axes, shift_seed, place_rel, place_ref)  # fmt: skip
            cfg = spec.scene_config()
        except SceneError as e:
            raise err(f"scene ({e.field})", str(e)) from e
        if expect is not None and cfg.sample is None:
            names = [o.name for o in cfg.objects]
            if expect not in names:
                raise err("expect", f"{expect!r} is not an object of the scene; objects: {names}")
            if place_ref is not None and place_ref not in names:
                raise err(
                    "expect.place.reference",
                    f"{place_ref!r} is not an object of the scene; objects: {names}",
                )
        out.append(spec)
    return tuple(out)


def load_episodes(path: str | Path) -> tuple[EpisodeSpec, ...]:
    """Load and validate an episode file."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise EpisodeSpecError(str(p), "-", "file", "does not exist")
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise EpisodeSpecError(str(p), "-", "yaml", f"not valid YAML ({e})") from e
    return parse_episodes(doc, str(p), p.parent)


def default_episode() -> EpisodeSpec:
    """The demo episode on the default scene (a spatial relation)."""
    return EpisodeSpec("demo", DEMO_COMMAND, "cube_0", command_type="relation", source="<demo>")


# default scene: cube_0 at y = -0.05, mug_0 at y = +0.20 -> the cube is right of the mug
DEMO_COMMAND = "could you pick up the cube to the right of the mug, please"
