"""nearest_distances against scipy's KD-tree (an independent implementation)."""

import numpy as np
from scipy.spatial import cKDTree

from perception.nearest import nearest_distances


def test_nearest_distances_match_a_kd_tree():
    rng = np.random.default_rng(0)
    for q, p in ((1, 1), (500, 3000), (3000, 7), (0, 5)):
        a, b = rng.normal(size=(q, 3)), rng.normal(size=(p, 3))
        want = cKDTree(b).query(a, k=1)[0] if q else np.zeros(0)
        np.testing.assert_allclose(nearest_distances(a, b), want, rtol=1e-12, atol=1e-12)
    assert np.all(np.isinf(nearest_distances(rng.normal(size=(4, 3)), np.zeros((0, 3)))))
