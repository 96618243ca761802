"""Perception modes: registry errors, frame mapping and point filtering of the Localizer mode."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from perception.capture import Capture, View
from sim.episodes.grounding import understand_command
from sim.episodes.perception_modes import (
    LocalizerMode,
    ModeSpec,
    Observation,
    PerceptionModeError,
    available_modes,
    build_mode,
)


def test_unknown_and_missing_modes_list_what_is_available(tmp_path):
    with pytest.raises(PerceptionModeError, match="modes:.*oracle"):
        ModeSpec("sam3")
    with pytest.raises(PerceptionModeError, match="geometry"):
        ModeSpec("oracle", "lidar")
    for mode in ("gasa", "no_gasa", "rbf", "backbone_alone", "cross_view"):
        with pytest.raises(PerceptionModeError, match="missing.*available modes"):
            build_mode(ModeSpec(mode, checkpoint_dir=str(tmp_path)))
    assert available_modes(str(tmp_path)) == ["trianguLang", "oracle", "gt_masks"]
    (tmp_path / "sim_backbone.pt").write_bytes(b"")
    (tmp_path / "decoder_rbf.pt").write_bytes(b"")
    (tmp_path / "gasa_decoder.pt").write_bytes(b"")
    assert available_modes(str(tmp_path)) == [
        "trianguLang",
        "oracle",
        "gt_masks",
        "gasa",
        "rbf",
        "backbone_alone",
    ]


def test_default_mode_follows_the_localizer_default_and_gasa_adds_the_decoder(tmp_path):
    import torch

    from perception.backbones.sim_backbone import SimBackboneNet, save_checkpoint
    from perception.localizer import LocalizerConfig
    from perception.modeling.build import build_decoder
    from perception.training.decoder_task import save_decoder

    torch.manual_seed(0)
    save_checkpoint(SimBackboneNet(), tmp_path / "sim_backbone.pt")
    dec = build_decoder("tiny", pix_dim=32)
    save_decoder(dec, tmp_path / "gasa_decoder.pt", "tiny", "bb", {})
    default = build_mode(ModeSpec("trianguLang", checkpoint_dir=str(tmp_path)))
    gasa = build_mode(ModeSpec("gasa", checkpoint_dir=str(tmp_path)))
    want_decoder = LocalizerConfig().decoder == "gasa"
    assert (default.localizer.decoder is not None) == want_decoder
    assert gasa.localizer.decoder is not None and gasa.localizer.decoder.cfg.pix_dim == 32


def _first_param(backbone):
    return next(iter(backbone.net.state_dict().values()))


def test_a_decoder_runs_on_the_backbone_it_was_trained_on_when_it_names_one(tmp_path):
    import subprocess
    import sys

    import torch

    from perception.backbones.sim_backbone import SimBackboneNet, save_checkpoint
    from perception.localizer import Localizer, LocalizerConfig
    from perception.modeling.build import build_decoder
    from perception.training.decoder_task import save_decoder
    from perception.weights import WeightsError

    torch.manual_seed(0)
    old = save_checkpoint(SimBackboneNet(), tmp_path / "sim_backbone.pt")
    old_w = _first_param(build_mode(ModeSpec("backbone_alone", checkpoint_dir=str(tmp_path)))
                         .localizer.backbone)  # fmt: skip
    save_decoder(build_decoder("tiny", pix_dim=32), tmp_path / "gasa_decoder.pt", "tiny", "bb", {})
    torch.manual_seed(1)
    newer = save_checkpoint(SimBackboneNet(), tmp_path / "newer.pt")
    # the staging script ships `newer` and keeps the old backbone for the decoder (float16)
    script = Path(__file__).parents[2] / "benchmarks" / "stage_backbone.py"
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    newer.rename(run_dir / "sim_backbone.pt")
    subprocess.run([sys.executable, str(script), str(run_dir), str(tmp_path), "--pair-decoder"],
                   check=True, capture_output=True)  # fmt: skip
    assert (tmp_path / "gasa_backbone.pt").is_file()
    blob = torch.load(tmp_path / "gasa_backbone.pt", weights_only=True)
    assert blob["stored_dtype"] == "float16"
    gasa = build_mode(ModeSpec("gasa", checkpoint_dir=str(tmp_path))).localizer
    alone = build_mode(ModeSpec("backbone_alone", checkpoint_dir=str(tmp_path))).localizer
    assert torch.allclose(_first_param(gasa.backbone), old_w, atol=1e-3)  # float16 rounding
    assert not torch.allclose(_first_param(alone.backbone), old_w, atol=1e-3)
    cfg = LocalizerConfig(decoder="gasa", decoder_checkpoint=str(tmp_path / "gasa_decoder.pt"))
    assert torch.allclose(_first_param(Localizer.from_config(cfg).backbone), old_w, atol=1e-3)
    (tmp_path / "gasa_backbone.pt").unlink()  # a decoder naming a missing file: one line
    with pytest.raises(WeightsError, match="gasa_backbone.pt, which is missing"):
        Localizer.from_config(cfg)
    with pytest.raises(PerceptionModeError, match="missing"):
        build_mode(ModeSpec("gasa", checkpoint_dir=str(tmp_path)))
    assert old.is_file()


class _FakeLocalizer:
    """Answers in view 0's camera frame, like a pose-free provider without the view-0 pose."""

    def __init__(self, pts_cam, c_cam, mask):
        self.geo = SimpleNamespace(points_world=pts_cam, valid=np.ones(mask.shape, bool))
        self.res = SimpleNamespace(
            status="found", message="ok", frame="cam:front", centroid_m=c_cam,
            centroid_view_m=c_cam, extent_m=np.array([0.05, 0.05, 0.05]), masks=mask,
            chosen_class=None, timings_s={"total": 0.1},
            to_json=lambda: {"status": "found"},
        )  # fmt: skip
        self.seen = None

    def locate(self, capture, parse):
        self.seen = capture
        self.res.chosen_class = parse.target.head
        return self.res

    def set_capture(self, capture):
        return SimpleNamespace(geometry=self.geo)


def test_localizer_mode_maps_view0_frame_to_base_and_filters_points():
    H = W = 4
    T0 = np.eye(4)
    T0[:3, 3] = [0.1, 0.2, 0.5]
    T0[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down
    views = tuple(
        View(n, np.zeros((H, W, 3), np.uint8), np.ones((H, W), np.float32), np.eye(3), T0)
        for n in ("front", "left")
    )
    cap = Capture(views)
    # object points 0.47 m below the camera (z = 0.03 in the base) on a 4 cm x 2 cm patch whose
    # long side runs along camera x = base x; one table point (z = 0)
    pts = np.zeros((2, H, W, 3), np.float32)
    pts[..., 0] = np.linspace(-0.02, 0.02, W)[None, None, :]
    pts[..., 1] = np.linspace(-0.01, 0.01, H)[None, :, None]
    pts[..., 2] = 0.47
    pts[0, 0, 0] = [0.0, 0.0, 0.5]
    mask = np.zeros((2, H, W), bool)
    mask[0] = True
    fake = _FakeLocalizer(pts, np.array([0.0, 0.0, 0.47]), mask)
    mode = LocalizerMode("trianguLang", fake, "posefree", "random")
    p = mode.locate(Observation(cap, {}, {}), understand_command("green cube"))
    assert np.allclose(p.centroid_m, [0.1, 0.2, 0.03])
    assert p.class_hint == "cube" and p.points_m is None  # body grasp: plan-view rectangle
    assert abs(abs(p.principal_axis_xy[0]) - 1.0) < 1e-6
    assert np.allclose(p.extent_m, [0.04, 0.02, 0.03], atol=1e-6)  # the table point dropped
    # pose-free perception sees only view 0's calibration
    assert fake.seen[0].T_world_cam is not None and fake.seen[1].T_world_cam is None
    p = mode.locate(Observation(cap, {}, {}), understand_command("white bowl"))
    assert p.class_hint == "bowl" and len(p.points_m) == H * W - 1  # rim grasp: the points
    assert np.allclose(p.points_m[:, 2], 0.03)


@pytest.mark.slow
def test_random_weight_localizer_episode_runs(cube_spec, fast_config):
    """Plumbing of the shipped-model mode (random weights when no checkpoint is shipped)."""
    import torch

    from sim.episodes.run import run_episode

    torch.set_num_threads(1)
    mode = build_mode(ModeSpec("trianguLang"))
    rec = run_episode(cube_spec, mode, fast_config)
    assert rec["failure"] != "error", rec.get("traceback")
    assert rec["perception"]["status"] in ("found", "not_found", "ambiguous")
    assert {"image_encoder", "decoder", "total"} <= set(rec["timings_s"]["perception_stages"])
