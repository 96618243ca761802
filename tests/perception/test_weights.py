"""Weights reach every model through LocalizerConfig / from_config: a tiny random SAM3 saved as
a transformers folder, a random DA3-small saved as safetensors, and every mistake a one-line
error with exit code 2 on the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from perception.localizer import Localizer, LocalizerConfig
from perception.weights import WeightsError, backbone_kwargs, geometry_kwargs
from sim.cli import main
from tests.mocks.sam3_folder import tiny_clip_tokenizer


@pytest.fixture(scope="module")
def small_capture(tmp_path_factory):
    from sim.world import World

    with World() as w:
        cap = w.capture(w.fixed_camera_names[:2])
    return cap


@pytest.mark.heavy
def test_from_config_builds_sam3_from_a_local_folder(tmp_path, small_capture):
    torch = pytest.importorskip("torch")
    from transformers import Sam3Model

    from perception.backbones.sam3 import Sam3Backbone, small_sam3_config

    torch.manual_seed(0)
    saved = Sam3Model(small_sam3_config())
    saved.save_pretrained(tmp_path)
    tiny_clip_tokenizer(tmp_path)
    cfg = LocalizerConfig(backbone="sam3", backbone_weights=str(tmp_path), decoder="none")
    loc = Localizer.from_config(cfg)
    assert isinstance(loc.backbone, Sam3Backbone)
    got = dict(loc.backbone.model.named_parameters())
    for name, p in list(saved.named_parameters())[:20]:
        assert torch.equal(got[name].cpu(), p.detach()), name
    result = loc.locate(small_capture, "the red cube")  # runs end to end on random weights
    assert result.status in ("found", "not_found", "ambiguous")
    assert len(result.masks) == len(small_capture)


@pytest.mark.heavy
@pytest.mark.slow
def test_from_config_loads_da3_weights_before_use(tmp_path):
    pytest.importorskip("depth_anything_3")
    from safetensors.torch import save_file

    from perception.geometry.da3 import DA3Config, DA3Provider, build_network

    net = build_network(DA3Config(random_init=True, seed=5))
    state = {k: v.clone().contiguous() for k, v in net.state_dict().items()}  # unshared
    path = tmp_path / "da3_small.safetensors"
    save_file(state, str(path))
    loc = Localizer.from_config(LocalizerConfig(geometry="da3", geometry_weights=str(path)))
    assert isinstance(loc.geometry, DA3Provider) and loc.geometry.config.weights == str(path)
    loc.prepare()  # what `robot` calls before motion: the network is built and loaded now
    key = next(iter(state))
    np.testing.assert_array_equal(
        loc.geometry.net.state_dict()[key].cpu().numpy(), state[key].numpy()
    )
    wrong = Localizer.from_config(
        LocalizerConfig(geometry="da3", geometry_weights=str(path), geometry_preset="da3-large")
    )
    with pytest.raises(ValueError, match="do not fit preset 'da3-large'"):
        wrong.prepare()


def test_weights_mistakes_are_refused_with_the_option_named(tmp_path):
    assert backbone_kwargs("sim", None) == {}
    assert backbone_kwargs("sim", str(tmp_path)) == {"checkpoint": str(tmp_path)}
    assert backbone_kwargs("sam3", str(tmp_path)) == {"weights": str(tmp_path)}
    assert geometry_kwargs("calibrated", None) == {}
    assert geometry_kwargs("da3", str(tmp_path), "da3-base") == {
        "weights": str(tmp_path),
        "model_name": "da3-base",
    }
    cases = [
        (lambda: backbone_kwargs("sam3", None), "needs --backbone-weights"),
        (lambda: backbone_kwargs("sim", "/no/such.pt"), "--backbone-weights /no/such.pt: no such"),
        (lambda: backbone_kwargs("clip", None), "unknown backbone 'clip'"),
        (lambda: geometry_kwargs("da3", None), "needs --geometry-weights"),
        (lambda: geometry_kwargs("posefree", str(tmp_path)), "takes no --geometry-weights"),
        (lambda: geometry_kwargs("lidar", None), "unknown geometry 'lidar'"),
    ]
    for fn, match in cases:
        with pytest.raises(WeightsError, match=match):
            fn()
    with pytest.raises(WeightsError, match="needs --backbone-weights"):
        Localizer.from_config(LocalizerConfig(backbone="sam3"))


@pytest.mark.parametrize(
    "flags,message",
    [
        (["--backbone", "sam3"], "error: backbone sam3 needs --backbone-weights"),
        (["--geometry", "da3"], "error: geometry da3 needs --geometry-weights"),
        (["--geometry", "da3", "--geometry-weights", "/nope"], "error: --geometry-weights /nope:"),
    ],
)
def test_locate_refuses_bad_weights_in_one_line(tmp_path, capsys, flags, message):
    from perception.capture import Capture, View

    Capture((View("a", np.zeros((8, 8, 3), np.uint8)),)).save(tmp_path / "cap")
    argv = ["locate", "--capture", str(tmp_path / "cap"), "--text", "the mug", "--out",
            str(tmp_path / "out"), *flags]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(message) and "\n" not in err


@pytest.mark.parametrize(
    "flags,message",
    [
        (["--backbone", "sam3"], "error: backbone sam3 needs --backbone-weights"),
        (["--geometry", "da3"], "error: geometry da3 needs --geometry-weights"),
        (["--backbone-weights", "/no/such.pt"], "error: --backbone-weights /no/such.pt: no such"),
        (["--perception", "no_pe", "--geometry", "da3"], "error: --backbone / --backbone-weights"),
    ],
)
def test_episode_refuses_bad_weights_in_one_line(tmp_path, capsys, flags, message):
    argv = ["episode", "--command", "pick up the red mug", "--out", str(tmp_path), *flags]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(message) and "\n" not in err, err
    assert not (tmp_path / "episode.json").exists()  # refused before any scene was built


@pytest.mark.heavy
@pytest.mark.slow
def test_episode_runs_on_a_sam3_folder(tmp_path, capsys):
    """`episode --backbone sam3 --backbone-weights DIR`: the tiny random SAM3 drives a whole
    episode (its answers are noise; the route through from_config is what is tested)."""
    torch = pytest.importorskip("torch")
    from transformers import Sam3Model

    from perception.backbones.sam3 import small_sam3_config

    torch.manual_seed(0)
    Sam3Model(small_sam3_config()).save_pretrained(tmp_path / "sam3")
    tiny_clip_tokenizer(tmp_path / "sam3")
    argv = ["episode", "--command", "pick up the red mug", "--out", str(tmp_path / "ep"),
            "--backbone", "sam3", "--backbone-weights", str(tmp_path / "sam3")]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr()
    rec = json.loads((tmp_path / "ep" / "episode.json").read_text())
    assert rec["mode"] == "trianguLang" and rec["weights"] == str(tmp_path / "sam3")
    assert rec["perception"]["status"] in ("found", "not_found", "ambiguous")
