"""Small worlds for the pick tests: the default table and rig with only the objects a test needs."""

import pytest


def make_world(*objects):
    """A World of the default scene holding only ``objects`` (ObjectSpec...)."""
    from sim.scene_yaml import load_scene
    from sim.world import World

    return World(load_scene(None).with_objects(tuple(objects)))


@pytest.fixture
def cube_world():
    from sim.scene import ObjectSpec

    world = make_world(ObjectSpec("cube_0", "cube", "green", (0.60, 0.05), 20.0, 1.0))
    yield world
    world.close()
