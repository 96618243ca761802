"""Helpers for the episode tests: stub perception modes and small explicit scenes."""

import numpy as np
import pytest


class StubPerception:
    """A perception mode that answers with a fixed base-frame centroid (or raises)."""

    name = "stub"
    geometry = "calibrated"
    weights = "none"

    def __init__(self, centroid_m=None, status="found", error=None, extent_m=None):
        self.centroid_m = None if centroid_m is None else np.asarray(centroid_m, float)
        self.extent_m = extent_m
        self.status, self.error = status, error
        self.calls = 0

    def understand(self, text):
        from sim.episodes.grounding import understand_command

        return understand_command(text)

    def locate(self, obs, parse):
        from sim.episodes.perception_modes import Perceived

        self.calls += 1
        if self.error is not None:
            raise self.error
        c = self.centroid_m
        return Perceived(
            status=self.status,
            message="stub",
            timings_s={"total": 0.0},
            detail={},
            centroid_m=c,
            centroid_view_m=c,
            extent_m=self.extent_m,
            class_hint="cube",
        )


def cube_objects():
    from sim.scene import ObjectSpec

    return (
        ObjectSpec("cube_0", "cube", "green", (0.60, 0.05), 20.0, 1.0),
        ObjectSpec("ball_0", "ball", "yellow", (0.62, -0.20), 0.0, 1.0),
    )


@pytest.fixture
def cube_spec():
    from sim.episodes.spec import EpisodeSpec

    return EpisodeSpec("cube", "please pick up the green cube", "cube_0", None, cube_objects())


@pytest.fixture
def fast_config():
    from sim.episodes.run import EpisodeConfig

    return EpisodeConfig(hold_s=0.2, report=False)
