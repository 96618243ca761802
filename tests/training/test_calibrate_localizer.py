"""Presence calibration of the decoder-free Localizer on (synthetic) training scenes."""

from __future__ import annotations

import numpy as np

from perception.training import calibrate_localizer as cl


def _named_phrases(scene, views) -> dict[bytes, set[str]]:
    """{first view's pixels: every training phrase that names an object visible in ``views``}."""
    from perception.training.vocab import load_vocabulary

    vocab, objs, phrases = load_vocabulary(), scene.objects_in(views), set()
    for i in np.flatnonzero(objs.visible):
        for cw in vocab.class_words(objs.cls[i], "train"):
            phrases.add(cw)
            phrases.update(f"{w} {cw}" for w in vocab.color_words(objs.color[i], "train"))
    return {scene.rgb[views[0]].tobytes(): phrases}


def _named_in_every_scene(root) -> dict[bytes, set[str]]:
    """Per scene of the folder (keyed by its first rig view): the phrases naming what it shows."""
    from perception.training.data import ShardStore
    from perception.training.eval_query import RIG_VIEWS

    named = {}
    for k in range(len(ShardStore(root))):
        for scene in ShardStore(root).scenes(k):
            named.update(_named_phrases(scene, RIG_VIEWS))
    return named


def test_calibration_labels_every_phrase_and_keeps_the_best_separating_rule(
    synth_data, small_backbone, monkeypatch
):
    named = _named_in_every_scene(synth_data)
    seen = []

    def values(loc, capture, phrase):  # a rule that separates named objects from absent ones
        seen.append(phrase)
        present = phrase in named[capture.views[0].rgb.tobytes()]
        return {"mask_max": 0.5, cl.INSTANCE_CONSENSUS: 0.9 if present else 0.2}

    monkeypatch.setattr(cl, "localizer_presence_values", values)
    res = cl.calibrate_backbone_presence(small_backbone(), synth_data, n_scenes=7, seeds=(0, 1, 2))
    assert res["n_present"] > 0 and res["n_absent"] > 0
    assert res["n_present"] + res["n_absent"] == len(seen)
    assert res["rule"] == cl.INSTANCE_CONSENSUS
    assert 0.2 < res["threshold"] <= 0.9 and res["heldout_balanced_acc"] == 1.0
    assert res["rules"]["mask_max"][1] == 0.5  # a constant tells nothing


def test_rule_values_come_from_the_localizer(synth_data, small_backbone):
    from perception.geometry import build_provider
    from perception.localizer import Localizer, LocalizerConfig
    from perception.training.data import ShardStore
    from perception.training.eval_query import SceneContext

    scene = next(iter(ShardStore(synth_data).scenes(0)))
    cap = SceneContext(scene, posefree=False).captures["calibrated"]
    loc = Localizer(
        small_backbone(), None, build_provider("calibrated"), LocalizerConfig(decoder="none")
    )
    v = cl.localizer_presence_values(loc, cap, "red cube")
    insts = loc.propose(cap, "red cube").instances
    assert v[cl.INSTANCE_CONSENSUS] == (insts[0].score if insts else 0.0)
    assert 0.0 <= v["mask_max"] <= 1.0


def test_free_views_get_their_own_threshold_for_a_moving_camera(
    small_backbone, monkeypatch, synth_data_8views
):
    """With 8-view scenes the free views (a wrist camera's kind) are calibrated on their own
    too: where objects look less confident there, their threshold is lower."""
    from perception.training.data import ShardStore
    from perception.training.eval_query import RIG_VIEWS

    named = {}
    for scene in ShardStore(synth_data_8views).scenes(0):
        for views in (RIG_VIEWS, cl.FREE_VIEWS):
            named.update(_named_phrases(scene, views))

    def values(loc, capture, phrase):
        moving = capture.views[0].name == f"v{cl.FREE_VIEWS[0]}"
        present = phrase in named[capture.views[0].rgb.tobytes()]
        v = (0.55 if present else 0.1) if moving else (0.9 if present else 0.2)
        return {"mask_max": 0.5, cl.INSTANCE_CONSENSUS: v}

    monkeypatch.setattr(cl, "localizer_presence_values", values)
    res = cl.calibrate_backbone_presence(
        small_backbone(), synth_data_8views, n_scenes=6, seeds=(0, 1, 2)
    )
    assert res["rule"] == cl.INSTANCE_CONSENSUS
    wrist = res["rig_thresholds"]["wrist"]
    assert 0.1 < wrist <= 0.55 and res["rig_heldout_balanced_acc"]["wrist"] == 1.0
    assert 0.2 < res["threshold"] <= 0.55  # one threshold for both sets must pass 0.55


def test_a_wrist_viewpoint_folder_calibrates_the_moving_camera(
    small_backbone, monkeypatch, synth_data, synth_data_8views
):
    """With moving_root, every 4-view capture of that folder is a moving camera's and the rig
    folder gives its rig views only."""
    from perception.training.data import ShardStore
    from perception.training.eval_query import RIG_VIEWS

    named, from_wrist = {}, set()
    for k in range(len(ShardStore(synth_data))):
        for scene in ShardStore(synth_data).scenes(k):
            named.update(_named_phrases(scene, RIG_VIEWS))
    for scene in ShardStore(synth_data_8views).scenes(0):
        for views in (RIG_VIEWS, cl.FREE_VIEWS):
            named.update(_named_phrases(scene, views))
            from_wrist.add(scene.rgb[views[0]].tobytes())
    kinds = []

    def values(loc, capture, phrase):
        key = capture.views[0].rgb.tobytes()
        moving, present = key in from_wrist, phrase in named[key]
        kinds.append(moving)
        v = (0.5 if present else 0.1) if moving else (0.9 if present else 0.2)
        return {"mask_max": 0.5, cl.INSTANCE_CONSENSUS: v}

    monkeypatch.setattr(cl, "localizer_presence_values", values)
    res = cl.calibrate_backbone_presence(
        small_backbone(), synth_data, n_scenes=6, seeds=(0,), moving_root=synth_data_8views
    )
    assert any(kinds) and not all(kinds)
    assert 0.1 < res["rig_thresholds"]["wrist"] <= 0.5
    assert res["rig_heldout_balanced_acc"]["wrist"] == 1.0


def test_a_decoder_calibrated_through_the_localizer_reads_presence_from_its_instances(
    synth_data, small_backbone
):
    """With the instance-consensus rule a GASA decoder's presence is its best 3D instance's
    consensus (not its presence head), and the calibration runs through that Localizer."""
    import torch

    from perception.geometry import build_provider
    from perception.localizer import Localizer, LocalizerConfig
    from perception.modeling.build import build_decoder
    from perception.modeling.pixel_inputs import pixel_channels
    from perception.presence import PresenceCalibration
    from perception.training.data import ShardStore
    from perception.training.eval_query import SceneContext

    torch.manual_seed(0)
    dec = build_decoder("tiny", pix_dim=16 + pixel_channels() + 1).eval()
    with torch.no_grad():  # every query confident, so instances exist to read
        dec.score_head.net[-1].bias.fill_(4.0)
    dec.presence = PresenceCalibration(cl.INSTANCE_CONSENSUS, 0.0)
    scene = next(iter(ShardStore(synth_data).scenes(0)))
    cap = SceneContext(scene, posefree=False).captures["calibrated"]
    loc = Localizer(small_backbone(), dec, build_provider("calibrated"),
                    LocalizerConfig(decoder="gasa"))  # fmt: skip
    prop = loc.propose(cap, "red cube")
    assert prop.instances, "a confident decoder proposes instances"
    assert prop.presence == prop.instances[0].score
    res = cl.calibrate_backbone_presence(small_backbone(), synth_data, n_scenes=3, seeds=(0,),
                                         decoder=dec)  # fmt: skip
    assert res["rule"] in cl.LOCALIZER_RULES and res["n_present"] > 0 and res["n_absent"] > 0


def test_more_training_folders_are_pooled_into_one_fit(synth_data, small_backbone, monkeypatch):
    """more_roots (a shifted world's training folders) add their phrases to the same fit: a
    folder whose absent phrases look more confident pushes the threshold up."""
    from perception.training.data import ShardStore
    from perception.training.eval_query import RIG_VIEWS

    named = {}
    for k in range(len(ShardStore(synth_data)))[:1]:
        for scene in ShardStore(synth_data).scenes(k):
            named.update(_named_phrases(scene, RIG_VIEWS))
    calls = {"n": 0}

    def values(loc, capture, phrase):
        calls["n"] += 1
        present = phrase in named[capture.views[0].rgb.tobytes()]
        second = calls["n"] > n_first  # the pooled folder's samples come after the first's
        score = 0.9 if present else (0.7 if second else 0.1)
        return {"mask_max": 0.5, cl.INSTANCE_CONSENSUS: score}

    monkeypatch.setattr(cl, "localizer_presence_values", values)
    n_first = 10**9
    alone = cl.calibrate_backbone_presence(small_backbone(), synth_data, n_scenes=3, seeds=(0,))
    n_first = calls["n"]
    both = cl.calibrate_backbone_presence(
        small_backbone(), synth_data, n_scenes=3, seeds=(0,), more_roots=(synth_data,)
    )
    n_alone = alone["n_present"] + alone["n_absent"]
    assert both["n_present"] + both["n_absent"] == 2 * n_alone
    assert 0.1 < alone["threshold"] < 0.7 < both["threshold"] <= 0.9


def test_two_weak_signals_are_combined_when_together_they_separate_better(
    synth_data, small_backbone, monkeypatch
):
    from perception.presence import MASK_AND_CONSENSUS, combined_presence

    named = _named_in_every_scene(synth_data)
    rng = np.random.default_rng(0)

    def values(loc, capture, phrase):  # logits a, b: a is noise, b = s - a; a + b tells presence
        s = 2.0 if phrase in named[capture.views[0].rgb.tobytes()] else -2.0
        a = rng.normal(0.0, 2.0)
        b = s - a + rng.normal(0.0, 0.3)
        sig = lambda z: float(1.0 / (1.0 + np.exp(-z)))  # noqa: E731
        return {"mask_max": sig(a), cl.INSTANCE_CONSENSUS: sig(b)}

    monkeypatch.setattr(cl, "localizer_presence_values", values)
    res = cl.calibrate_backbone_presence(small_backbone(), synth_data, n_scenes=7, seeds=(0, 1, 2))
    assert res["rule"] == MASK_AND_CONSENSUS
    single = max(res["rules"]["mask_max"][1], res["rules"][cl.INSTANCE_CONSENSUS][1])
    assert res["heldout_balanced_acc"] > 0.95 and res["heldout_balanced_acc"] > single + 0.05
    w0, w1, w2 = res["weights"]
    assert w1 > 0 and w2 > 0 and abs(w1 - w2) < 0.3 * max(w1, w2)  # both count, about alike
    assert combined_presence(res["weights"], 0.9, 0.9) > combined_presence(res["weights"], 0.1, 0.1)


def test_fit_logistic_finds_the_separating_direction():
    from perception.training.calibrate import fit_logistic

    rng = np.random.default_rng(1)
    x = rng.normal(size=(400, 2))
    y = x[:, 0] - 2 * x[:, 1] + 0.5 > 0
    w = fit_logistic(x, y)
    assert np.mean((np.c_[np.ones(400), x] @ w > 0) == y) > 0.97
    assert w[1] > 0 > w[2] and abs(w[2] / w[1] + 2) < 0.5
