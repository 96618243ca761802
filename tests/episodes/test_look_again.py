"""Look again (wrist rig): when to take more views, where from, and that an episode does it."""

import numpy as np

from sim.episodes.look_again import LookAgainConfig, _targets, viewpoints_around
from sim.episodes.perception_modes import Perceived
from sim.episodes.run import EpisodeConfig, run_episode
from sim.episodes.spec import EpisodeSpec

from .conftest import cube_objects


def _answer(status, candidates, chosen=None, frame="world"):
    detail = {"candidates": candidates, "chosen_index": chosen, "frame": frame}
    return Perceived(status=status, message="", timings_s={}, detail=detail)


def _cand(x, score, views=(0, 1)):
    return {"center_m": [x, 0.0, 0.03], "score": score, "views": list(views)}


def test_which_answers_are_worth_another_look():
    cfg = LookAgainConfig()
    weak = _answer("not_found", [_cand(0.5, 0.4), _cand(0.7, 0.1)])
    assert [t[0] for t in _targets(weak, 0.6, cfg)] == [0.5]  # 0.4 >= 0.5 x 0.6; 0.1 is not
    assert _targets(_answer("not_found", [_cand(0.5, 0.2)]), 0.6, cfg) == []  # no evidence
    two = _answer("ambiguous", [_cand(0.5, 0.9), _cand(0.7, 0.8), _cand(0.8, 0.7)])
    assert [t[0] for t in _targets(two, 0.6, cfg)] == [0.5, 0.7]  # the best two
    once = _answer("found", [_cand(0.5, 0.9, views=(2,))], chosen=0)
    assert [t[0] for t in _targets(once, 0.6, cfg)] == [0.5]  # seen in one view only
    assert _targets(_answer("found", [_cand(0.5, 0.9)], chosen=0), 0.6, cfg) == []
    contested = _answer("not_found", [])
    contested.detail["contested"] = [_cand(0.6, 0.2), _cand(0.8, 0.5)]
    assert [t[0] for t in _targets(contested, 0.6, cfg)] == [0.8]  # another class won it
    rival = _answer("found", [_cand(0.5, 0.9)], chosen=0)
    rival.detail["contested"] = [_cand(0.7, 0.3), _cand(0.8, 0.6)]
    assert _targets(rival, 0.6, cfg) == []  # off by default (measured: it cost episodes)
    on = LookAgainConfig(contested=True)
    assert [t[0] for t in _targets(rival, 0.6, on)] == [0.5, 0.8]  # the chosen and its rival
    cam = _answer("not_found", [_cand(0.5, 0.5)], frame="cam:wrist0")
    assert _targets(cam, 0.6, cfg) == []  # not in the base frame: nowhere to look


def test_viewpoints_surround_the_candidate_from_the_robot_side():
    cfg = LookAgainConfig()
    c = np.array([0.6, 0.1, 0.03])
    vps = viewpoints_around([c], cfg)
    assert len(vps) == len(cfg.azimuths_deg)
    for cam, look in vps:
        assert np.allclose(look, c)
        assert np.isclose(np.linalg.norm(np.array(cam) - c), cfg.distance_m)
        assert cam[0] < c[0] and cam[2] > c[2] + 0.25  # from the robot's side, from above
    ys = sorted(cam[1] for cam, _ in vps)
    assert ys[0] < c[1] < ys[-1]  # both flanks


class _UnsureFirst:
    """not_found with evidence on the first scan, found once more views came."""

    name, geometry, weights = "stub", "calibrated", "none"

    def __init__(self, c):
        self.c, self.n_views = np.asarray(c, float), []

    def understand(self, text):
        from sim.episodes.grounding import understand_command

        return understand_command(text)

    def locate(self, obs, parse):
        self.n_views.append(len(obs.capture.views))
        if len(self.n_views) == 1:
            return _answer("not_found", [{"center_m": self.c.tolist(), "score": 0.45,
                                          "views": [0]}])  # fmt: skip
        return Perceived(status="found", message="stub", timings_s={}, detail={},
                         centroid_m=self.c, extent_m=np.array([0.05, 0.05, 0.05]))  # fmt: skip


def test_a_wrist_episode_looks_again_and_reports_the_round():
    objs = cube_objects()
    cube = next(o for o in objs if o.name == "cube_0")
    c = np.array([cube.xy[0], cube.xy[1], 0.025])
    spec = EpisodeSpec("la", "pick up the green cube", "cube_0", objects=objs)
    perc = _UnsureFirst(c)
    rec = run_episode(spec, perc, EpisodeConfig(rig="wrist", hold_s=0.2, report=False))
    assert perc.n_views[0] == 4 and perc.n_views[1] > 4  # the second answer saw more views
    (rnd,) = rec["scan"]["rounds"]
    assert rnd["status_before"] == "not_found" and rnd["status_after"] == "found"
    assert rnd["views"] == perc.n_views[1] - 4 == rec["scan"]["views"] - 4
    assert rec["success"], rec["failure_message"]
    off = run_episode(spec, _UnsureFirst(c),
                      EpisodeConfig(rig="wrist", report=False, look_again_rounds=0))  # fmt: skip
    assert off["failure"] == "not_found" and "scan" not in off
