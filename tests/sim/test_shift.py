"""Shifted worlds (sim/shift.py): axes, purity, rigs that see the table, clutter, episode files."""

from __future__ import annotations

import numpy as np
import pytest

from sim.objects import load_vocabulary
from sim.scene_yaml import load_scene
from sim.shift import (
    AXES,
    MAX_OBJECTS,
    PICK_CENTRE_M,
    RESOLUTIONS,
    ShiftError,
    parse_axes,
    shift_objects,
    shift_scene,
)


def random_scene():
    from importlib import resources

    return load_scene(str(resources.files("scenes") / "tabletop_random.yaml"))


def test_axes_are_parsed_and_bad_ones_named():
    assert parse_axes(["none"]) == ()
    assert parse_axes(["all"]) == AXES
    assert parse_axes(["noise", "camera"]) == ("camera", "noise")  # canonical order
    with pytest.raises(ShiftError, match="unknown shift axis 'fog'"):
        parse_axes(["fog"])
    with pytest.raises(ShiftError, match="'none' cannot be combined"):
        parse_axes(["none", "noise"])


def test_a_shifted_scene_is_a_pure_function_of_its_seed():
    cfg = load_scene(None)
    a, b, c = (shift_scene(cfg, AXES, s) for s in (5, 5, 6))
    assert a == b and a != c
    assert shift_scene(cfg, (), 5) == cfg


@pytest.mark.parametrize("seed", range(12))
def test_shifted_rigs_and_lights_are_in_their_ranges(seed):
    cfg = shift_scene(load_scene(None), ("camera", "lighting"), seed)
    fixed = [c for c in cfg.cameras if c.mount is None]
    assert 2 <= len(fixed) <= 6
    assert any(c.mount for c in cfg.cameras)  # the wrist camera stays
    assert {(c.width, c.height) for c in fixed} <= set(RESOLUTIONS)
    for c in fixed:  # the middle of the pickable area projects inside every image
        R = c.R_parent_cam()
        p = R.T @ (np.array(PICK_CENTRE_M) - np.array(c.pos))
        u, v = (c.K() @ (p / p[2]))[:2]
        assert p[2] > 0.5 and 0 <= u < c.width and 0 <= v < c.height
    assert 1 <= len(cfg.lights) <= 3 and cfg.lights[0].castshadow
    assert cfg.render.shadow_size > 0


@pytest.mark.parametrize("seed", range(8))
def test_cluttered_objects_are_valid_dense_and_sometimes_stacked(seed):
    objs = shift_objects(random_scene(), ("clutter", "appearance"), seed, load_vocabulary())
    assert 7 <= len(objs) <= MAX_OBJECTS
    random_scene().with_objects(objs)  # validates: no overlaps, shades of their names
    assert all(o.rgb is not None for o in objs)


def test_clutter_brings_duplicates_and_stacks_over_seeds():
    vocab = load_vocabulary()
    dup = stacked = 0
    for seed in range(20):
        objs = shift_objects(random_scene(), ("clutter",), seed, vocab)
        pairs = [(o.cls, o.color) for o in objs]
        dup += len(pairs) > len(set(pairs))
        stacked += any(o.on for o in objs)
    assert dup >= 10 and stacked >= 5


def test_a_scene_without_sampling_cannot_draw_objects():
    with pytest.raises(ShiftError, match="samples no objects"):
        shift_objects(load_scene(None), ("clutter",), 0, load_vocabulary())


def test_sensor_axes_keep_masks_exact_and_report_a_wrong_calibration():
    from sim.world import World

    cfg = random_scene()
    cfg = cfg.with_objects(shift_objects(cfg, (), 3, load_vocabulary()))
    with World(cfg, seed=3) as w:
        exact = w.capture_with_masks(w.fixed_camera_names)
    with World(shift_scene(cfg, ("noise", "calibration"), 3), seed=3) as w:
        a = w.capture_with_masks(w.fixed_camera_names)
        b = w.capture_with_masks(w.fixed_camera_names)
    for name in exact.masks:
        assert np.array_equal(exact.masks[name], a.masks[name])
    for ve, va, vb in zip(exact.capture.views, a.capture.views, b.capture.views, strict=True):
        dt = np.linalg.norm(va.T_world_cam[:3, 3] - ve.T_world_cam[:3, 3])
        assert 0 < dt < 0.02
        assert np.array_equal(va.T_world_cam, vb.T_world_cam)  # one calibration per world
        assert not np.array_equal(va.depth_m, vb.depth_m)  # fresh noise per capture
        assert (va.depth_m == 0).mean() > (ve.depth_m == 0).mean()


def test_shapes_vary_within_their_ranges_and_bring_novel_classes():
    vocab = load_vocabulary()
    novel = set(vocab.of_kind("novel"))
    seen_novel, varied = set(), 0
    for seed in range(10):
        objs = shift_objects(random_scene(), ("shapes",), seed, vocab)
        random_scene().with_objects(objs)  # validates every factor against its range
        seen_novel |= {o.cls for o in objs} & novel
        varied += sum(bool(o.shape) for o in objs)
    assert len(seen_novel) >= 5 and varied >= 10


def test_clutter_scatters_distractors_that_no_command_names():
    from sim.episodes.commands import TYPES, draw_command
    from sim.world import World

    vocab = load_vocabulary()
    objs = shift_objects(random_scene(), ("clutter",), 4, vocab)
    distractors = {o.name for o in objs if vocab.classes[o.cls].kind == "distractor"}
    assert 1 <= len(distractors) <= 3
    with World(random_scene().with_objects(objs)) as w:
        states = w.object_states()
        visible = {s.name for s in states}
        for k, ctype in enumerate(TYPES * 4):
            cmd = draw_command(ctype, states, visible, vocab, np.random.default_rng(k))
            assert cmd is None or cmd.expect not in distractors


def test_bad_shapes_and_episode_shifts_name_the_file_and_field(tmp_path):
    from sim.episodes.spec import EpisodeSpecError, load_episodes
    from sim.scene import ObjectSpec, SceneError

    with pytest.raises(SceneError, match=r"objects\[0\]\.shape\.height: 2\.0 not allowed"):
        load_scene(None).with_objects(
            (ObjectSpec("m", "mug", "red", (0.6, 0.0), shape=(("height", 2.0),)),)
        )
    with pytest.raises(SceneError, match=r"shape\.edge: 1\.1 not allowed; allowed: none"):
        load_scene(None).with_objects(
            (ObjectSpec("c", "cube", "red", (0.6, 0.0), shape=(("edge", 1.1),)),)
        )
    f = tmp_path / "e.yaml"
    f.write_text(
        "episodes:\n- id: a\n  command: pick up the mug\n  expect: mug_0\n"
        "  scene: {shift: {axes: [fog], seed: 1}}\n"
    )
    with pytest.raises(EpisodeSpecError, match=r"e\.yaml: episode 'a': scene\.shift\.axes: "
                       r"unknown shift axis 'fog'; allowed: none, clutter"):  # fmt: skip
        load_episodes(f)


def test_an_episode_file_round_trips_a_shifted_episode(tmp_path):
    from sim.episodes.generate import generate_episodes, write_episodes
    from sim.episodes.spec import load_episodes

    specs = generate_episodes(2, 2_000_000, ("plain", "relation"), AXES)
    write_episodes(tmp_path / "e.yaml", specs)
    back = load_episodes(tmp_path / "e.yaml")
    assert back == specs and all(s.shift == AXES for s in back)
    assert back[0].scene_config() == specs[0].scene_config()


def test_an_episode_file_of_several_axes_loads_back(tmp_path):
    """Ids of a world of some axes carry them joined with '+' (bench --shift noise clutter):
    the file bench writes must load for `episode --episodes F --id ID`."""
    from sim.episodes.generate import generate_episodes, write_episodes
    from sim.episodes.spec import load_episodes

    specs = generate_episodes(1, 2_000_000, ("plain",), ("clutter", "noise"))
    assert "clutter+noise" in specs[0].id
    write_episodes(tmp_path / "e.yaml", specs)
    assert load_episodes(tmp_path / "e.yaml") == specs


def test_varied_shapes_and_patterns_are_what_is_rendered_and_simulated():
    from sim.bench_sim import object_surface_errors
    from sim.objects import pattern_colours
    from sim.scene import ObjectSpec
    from sim.world import World

    objs = (
        ObjectSpec("mug_0", "mug", "red", (0.6, 0.2), 0, 1.0,
                   shape=(("height", 1.2), ("handle_reach", 1.3)), pattern="stripes"),
        ObjectSpec("can_0", "can", "yellow", (0.55, -0.2), shape=(("height", 0.75),)),
        ObjectSpec("bottle_0", "bottle", "blue", (0.75, -0.05), pattern="two_tone"),
    )  # fmt: skip
    with World(load_scene(None).with_objects(objs)) as w:
        st = {s.name: s for s in w.object_states()}
        assert st["can_0"].size_m[2] == pytest.approx(0.122 * 0.75, abs=1e-3)
        assert st["mug_0"].size_m[2] == pytest.approx(0.090 * 1.2, abs=1e-3)
        for v in w.render():  # the drawn surfaces are the true (varied) shapes
            for name, (mean_m, _, _) in object_surface_errors(w, v).items():
                assert mean_m < 5e-4, (v.name, name)
        geom_rgb = w.model.geom_rgba[w._obj_geom_ids["mug_0"], :3]
        assert len({tuple(np.round(c, 3)) for c in geom_rgb}) == 2  # two tones in stripes
    assert pattern_colours(1, "stripes", (1.0, 0.0, 0.0)) == [(1.0, 0.0, 0.0)]  # nothing to stripe
    two = pattern_colours(6, "two_tone", (0.2, 0.3, 0.8))
    assert two[0] == (0.2, 0.3, 0.8) and two[-1] == pytest.approx((0.12, 0.18, 0.48))
