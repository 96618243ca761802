"""The instance classifier's training run end to end on synthetic shards: crops, steps,
resume, the checkpoint the sim backbone loads beside its own."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from perception.backbones.instance_classes import OTHER, load_instance_classifier
from perception.training.data import ShardStore
from perception.training.instance_classes import MIN_PX, folder_samples, jitter_mask, main
from perception.training.vocab import load_vocabulary


def test_jittered_masks_stay_near_the_truth_and_never_empty():
    rng = np.random.default_rng(0)
    m = np.zeros((40, 40), bool)
    m[10:22, 12:26] = True
    grown = cv2.dilate(m.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=2).astype(bool)
    changed = 0
    for _ in range(50):
        j = jitter_mask(m, rng)
        assert j.sum() >= MIN_PX // 2 and not (j & ~grown).any()  # within two pixels
        changed += not np.array_equal(j, m)
    assert 20 < changed < 50  # most, not all, masks are changed


def test_every_visible_object_view_is_a_sample(synth_data):
    classes = tuple(load_vocabulary().with_novel().classes) + (OTHER,)
    d = folder_samples(synth_data, classes, np.random.default_rng(0), jitter=False)
    n = 0
    for k in range(len(ShardStore(synth_data))):
        for sc in ShardStore(synth_data).scenes(k):
            for v in range(sc.n_views):
                n += sum(
                    (sc.mask[v] == j).sum() >= MIN_PX for j in range(1, len(sc.objects.cls) + 1)
                )
    assert len(d["y"]) == n and d["x"].shape[1:] == (5, 24, 24)
    assert set(d["y"].tolist()) <= set(range(len(classes) - 1))  # synthetic: trained classes
    assert (d["side_m"] > 0).all()


def test_training_writes_a_loadable_classifier_and_resumes(synth_data, tmp_path, capsys):
    out = tmp_path / "run"

    def args(steps):
        return ["--out", str(out), "--train", str(synth_data), "--val", str(synth_data),
                "--steps", str(steps), "--batch", "32", "--width", "8",
                "--save-every", "10"]  # fmt: skip

    assert main(args(20)) == 0
    clf = load_instance_classifier(out / "classifier.pt")
    assert clf.classes[-1] == OTHER and len(clf.classes) == 17
    m = json.loads((out / "metrics.json").read_text())
    assert m["steps"] == 20 and 0.0 <= m["val"][synth_data.name]["accuracy"] <= 1.0
    assert main(args(30)) == 0  # continues from step 20
    assert "resumed at step 20" in capsys.readouterr().out
    assert json.loads((out / "metrics.json").read_text())["steps"] == 30
    with pytest.raises(SystemExit):
        main(["--out", str(out), "--train", str(tmp_path)])  # no shards there
