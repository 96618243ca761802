"""nearest_distances against scipy's KD-tree (an independent implementation)."""

import numpy as np
from scipy.spatial import cKDTree

from perception.nearest import nearest_distances, nearest_owner


def test_nearest_distances_match_a_kd_tree():
    rng = np.random.default_rng(0)
    for q, p in ((1, 1), (500, 3000), (3000, 7), (0, 5)):
        a, b = rng.normal(size=(q, 3)), rng.normal(size=(p, 3))
        want = cKDTree(b).query(a, k=1)[0] if q else np.zeros(0)
        np.testing.assert_allclose(nearest_distances(a, b), want, rtol=1e-12, atol=1e-12)
    assert np.all(np.isinf(nearest_distances(rng.normal(size=(4, 3)), np.zeros((0, 3)))))


def test_nearest_owner_is_the_argmin_of_the_distances_to_each_cloud():
    rng = np.random.default_rng(1)
    for _ in range(50):
        clouds = [rng.normal(size=(int(rng.integers(1, 60)), 3)) + rng.normal(size=3)
                  for _ in range(int(rng.integers(1, 9)))]  # fmt: skip
        q = rng.normal(size=(int(rng.integers(1, 200)), 3))
        want = np.stack([nearest_distances(q, c) for c in clouds]).argmin(axis=0)
        np.testing.assert_array_equal(nearest_owner(q, clouds), want)
    assert nearest_owner(np.zeros((0, 3)), [np.ones((2, 3))]).shape == (0,)
    # an empty cloud owns nothing
    np.testing.assert_array_equal(
        nearest_owner(np.ones((3, 3)), [np.zeros((0, 3)), np.ones((1, 3))]), [1, 1, 1]
    )
