"""Episode files: validation errors name the episode and the field; round trips; types."""

from pathlib import Path

import pytest

from sim.episodes.spec import EpisodeSpecError, infer_command_type, load_episodes, parse_episodes

GOOD = {
    "id": "e1",
    "command": "pick up the red mug",
    "expect": "mug_a",
    "scene": {"objects": [{"name": "mug_a", "class": "mug", "color": "red", "xy": [0.6, 0.2]}]},
}


def _with(**changes):
    d = {**GOOD, **changes}
    return {"episodes": [d]}


@pytest.mark.parametrize(
    "doc, field",
    [
        (_with(expect="mug_z"), "expect"),
        (_with(command=""), "command"),
        (_with(colour="red"), "colour"),
        (_with(expect_failure="crashed", expect=None), "expect_failure"),
        (_with(expect_failure="ambiguous"), "expect_failure"),
        (_with(type="spatial"), "type"),
        (
            _with(
                scene={
                    "objects": [{"name": "m", "class": "trombone", "color": "red", "xy": [0.6, 0]}]
                }
            ),
            "class",
        ),
        (
            _with(
                scene={"objects": [{"name": "m", "class": "mug", "color": "red", "xy": [2.0, 0]}]}
            ),
            "xy",
        ),
        (_with(scene={"base": "no_such_scene.yaml"}), "scene"),
        (_with(scene={"lights": []}), "scene.lights"),
        ({"episodes": [GOOD, GOOD]}, "id"),
    ],
)
def test_bad_episode_names_episode_and_field(doc, field):
    with pytest.raises(EpisodeSpecError) as e:
        parse_episodes(doc, "f.yaml")
    assert e.value.field.startswith(field) or field in e.value.field
    assert "e1" in str(e.value) and "f.yaml" in str(e.value) and field in str(e.value)


def test_missing_expect_and_bad_id_are_named():
    d = dict(GOOD)
    del d["expect"]
    with pytest.raises(EpisodeSpecError, match="'e1'.*expect"):
        parse_episodes({"episodes": [d]}, "f.yaml")
    with pytest.raises(EpisodeSpecError, match="#0.*id"):
        parse_episodes({"episodes": [{**GOOD, "id": "bad id!"}]}, "f.yaml")
    with pytest.raises(EpisodeSpecError, match="episodes"):
        parse_episodes({"runs": []}, "f.yaml")


def test_round_trip_and_packaged_file(tmp_path):
    from sim.episodes.generate import write_episodes

    specs = load_episodes(Path(__file__).parents[2] / "scenes" / "episodes" / "basic.yaml")
    ids = [s.id for s in specs]
    assert len(set(ids)) == len(ids) >= 6
    write_episodes(tmp_path / "e.yaml", specs)
    assert load_episodes(tmp_path / "e.yaml") == specs
    types = {
        s.command_type or infer_command_type(s.command, s.expect, s.expect_failure) for s in specs
    }
    assert {"plain", "colour", "qualifier", "relation", "absent", "ambiguous"} <= types


@pytest.mark.parametrize(
    "command, expect, want",
    [
        ("grab the mug please", "m", "plain"),
        ("could you grab the crimson mug", "m", "colour"),
        ("pick up the leftmost mug", "m", "qualifier"),
        ("take the cube left of the bowl", "m", "relation"),
        ("pick up the trombone", None, "absent"),
    ],
)
def test_command_type_inference(command, expect, want):
    assert infer_command_type(command, expect) == want
