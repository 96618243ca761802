"""The decoder trains on any registered backbone's features: `train --backbone sam3
--backbone-weights DIR` with SAM3's tiny random configuration, end to end (feature cache ->
decoder steps -> calibrated checkpoint -> the Localizer loads it beside that backbone and
locates), and every mistake a one-line error."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch
import yaml

from perception.localizer import Localizer, LocalizerConfig
from perception.weights import WeightsError
from sim.cli import main
from tests.mocks.sam3_folder import tiny_sam3_folder

pytestmark = pytest.mark.heavy

DECODER = {
    "config": "paper",
    # D = 256 and 256 pixel channels are SAM3's; the rest kept small for a CPU test
    "overrides": {
        "layers": 1,
        "heads": 4,
        "ffn_dim": 64,
        "num_queries": 4,
        "kernel_hidden": 8,
        "pe_bands": 4,
    },  # fmt: skip
    "n_views": 3,
    "batch_size": 2,
    "val_every": 1000,
    "train": {"steps": 6, "warmup_steps": 1, "lr": 1e-3, "ckpt_every": 3, "log_every": 1},
}


@pytest.fixture(scope="module")
def sam3_run(synth_data, tmp_path_factory):
    root = tmp_path_factory.mktemp("sam3run")
    weights = tiny_sam3_folder(root / "sam3")
    recipe = root / "recipe.yaml"
    recipe.write_text(yaml.safe_dump({
        "name": "sam3_tiny", "out": str(root / "run"), "ship": str(root / "ship"),
        "train_data": str(synth_data), "val_data": str(synth_data), "threads": 1,
        "cache": {"max_scenes": 5, "val_scenes": 2}, "decoder": DECODER,
    }))  # fmt: skip
    code = main(["train", "--config", str(recipe), "--backbone", "sam3",
                 "--backbone-weights", str(weights), "--no-progress"])  # fmt: skip
    return root, weights, code


def test_the_cache_holds_sam3_features_at_its_own_resolutions(sam3_run):
    root, weights, code = sam3_run
    assert code == 0
    meta = json.loads((root / "run" / "cache" / "train" / "meta.json").read_text())
    assert meta["source"] == "backbone" and meta["backbone"] == "sam3"
    assert meta["weights"] == str(weights) and meta["scenes"] == 5
    assert meta["d_pix"] == 256 and meta["d_model"] == 256
    ph, pw = meta["pixel_hw"]
    labels = np.load(root / "run" / "cache" / "train" / "label2.npy")
    assert labels.shape == (5, meta["views"], ph, pw) and labels.max() > 0  # objects labelled
    blob = torch.load(root / "run" / "cache" / "train" / "images" / "scene_000000.pt",
                      weights_only=True)  # fmt: skip
    assert blob["n_views"] == meta["views"] and any(k.startswith("fpn") for k in blob["tensors"])
    # the position encodings depend on the image size alone: stored once, not per scene
    shared = torch.load(root / "run" / "cache" / "train" / "images" / "shared.pt",
                        weights_only=True)  # fmt: skip
    assert shared and all(k.startswith("pos") and t.shape[0] == 1 for k, t in shared.items())
    assert not set(shared) & set(blob["tensors"])
    assert not (root / "run" / "pretrain").exists()  # a frozen SAM3 is not pretrained


def test_the_decoder_trained_and_records_its_backbone(sam3_run):
    root, _, _ = sam3_run
    ckpt = root / "run" / "decoder" / "gasa_decoder.pt"
    blob = torch.load(ckpt, weights_only=True)
    assert blob["backbone_name"] == "sam3" and blob["presence_rule"] is not None
    with (root / "run" / "decoder" / "loss_curve.csv").open() as f:
        losses = [float(r["loss"]) for r in csv.DictReader(f)]
    assert len(losses) == 6 and all(np.isfinite(losses))
    assert losses[-1] < losses[0]  # the frozen SAM3's features train the decoder
    metrics = json.loads((root / "ship" / "decoder_metrics.json").read_text())
    assert 0.0 <= metrics["miou_oracle"] <= 1.0
    assert (root / "ship" / "gasa_decoder.pt").exists()
    assert not (root / "ship" / "sim_backbone.pt").exists()  # SAM3 ships as it is


def test_the_localizer_runs_the_trained_decoder_on_sam3(sam3_run):
    from sim.world import World

    root, weights, _ = sam3_run
    cfg = LocalizerConfig(backbone="sam3", backbone_weights=str(weights), decoder="gasa",
                          decoder_checkpoint=str(root / "ship" / "gasa_decoder.pt"))  # fmt: skip
    loc = Localizer.from_config(cfg)
    assert loc.decoder.backbone_name == "sam3" and loc.calibration is not None
    with World() as w:
        cap = w.capture(w.fixed_camera_names[:2])
    res = loc.locate(cap, "the red mug")
    assert res.status in ("found", "not_found", "ambiguous")
    assert 0.0 <= res.presence_prob <= 1.0 and "decoder" in res.timings_s


def test_a_decoder_refuses_a_backbone_it_was_not_trained_on(sam3_run):
    root, _, _ = sam3_run
    cfg = LocalizerConfig(backbone="sim", decoder="gasa",
                          decoder_checkpoint=str(root / "ship" / "gasa_decoder.pt"))  # fmt: skip
    with pytest.raises(WeightsError, match="trained on sam3 features"):
        Localizer.from_config(cfg)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--backbone", "sam3"], "error: backbone sam3 needs weights"),
        (["--backbone", "sam3", "--backbone-weights", "/no/such/dir"], "no such file or folder"),
        (["--backbone", "nope"], "error: backbone 'nope'; registered:"),
    ],
)
def test_bad_backbone_arguments_are_one_line_errors(tmp_path, capsys, synth_data, extra, message):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(yaml.safe_dump({"name": "x", "out": str(tmp_path / "run"),
                                      "train_data": str(synth_data),
                                      "val_data": str(synth_data)}))  # fmt: skip
    assert main(["train", "--config", str(recipe), *extra]) == 2
    out = capsys.readouterr().out.strip()
    assert message in out and len(out.splitlines()) == 1
    assert not (tmp_path / "run").exists()  # refused before any stage
