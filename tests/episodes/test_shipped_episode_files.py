"""Every hand-written episode file the project ships loads: its scenes validate (footprints,
supports) and its expectations name objects of their scenes."""

from pathlib import Path

import pytest

from sim.episodes.spec import load_episodes

FILES = sorted((Path(__file__).parents[2] / "scenes" / "episodes").glob("*.yaml"))


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_a_shipped_episode_file_loads(path):
    specs = load_episodes(path)
    assert specs
    for s in specs:
        names = {o.name for o in s.objects} if s.objects else None
        if s.expect is not None and names is not None:
            assert s.expect in names, (s.id, s.expect)


def test_the_loads_file_expects_every_loaded_box_refused():
    specs = {s.id: s for s in load_episodes(Path(FILES[0]).parent / "loads.yaml")}
    loaded = [s for s in specs.values() if s.expect_failure == "blocked"]
    assert len(loaded) == 4 and all(s.expect is None for s in loaded)
