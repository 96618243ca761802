"""Semantic backbones: MiniLM text encoder, the compact sim backbone, registry, SAM3 adapter."""

from __future__ import annotations

import importlib.util
import time

import numpy as np
import pytest
import torch

from perception.backbones import (
    BACKBONES,
    BackboneError,
    UnknownBackboneError,
    backbone_class,
    build_backbone,
)
from perception.backbones.sim_backbone import (
    SimBackbone,
    SimBackboneConfig,
    SimBackboneNet,
    count_parameters,
    grow_context,
    save_checkpoint,
)
from perception.backbones.text import MiniLMTextEncoder


@pytest.fixture(scope="module")
def text_encoder() -> MiniLMTextEncoder:
    return MiniLMTextEncoder()


@pytest.fixture(scope="module")
def sim_backbone(text_encoder) -> SimBackbone:
    return SimBackbone(text_encoder=text_encoder, seed=0)


def _rgb(n: int = 4, size: int = 64, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, size, size, 3), dtype=np.uint8)


# ---- text encoder ------------------------------------------------------------------------------


def test_text_encoder_semantics_and_shapes(text_encoder) -> None:
    f = text_encoder.encode(["mug", "cup", "banana", "the red mug left of the bowl"])
    p = f.pooled
    assert p.shape == (4, 384)
    torch.testing.assert_close(p.norm(dim=1), torch.ones(4))
    assert float(p[0] @ p[1]) > float(p[0] @ p[2]) + 0.2
    assert f.tokens.shape[:2] == f.padding_mask.shape and f.tokens.shape[2] == 384
    # Short queries are padded to the longest one; padding is masked, real tokens are not.
    assert f.padding_mask[0].any() and not f.padding_mask[3].any()
    one = text_encoder.encode("mug")
    torch.testing.assert_close(one.pooled[0], p[0])
    n = (~one.padding_mask[0]).sum()
    torch.testing.assert_close(one.tokens[0, :n], f.tokens[0, :n])


@pytest.mark.parametrize("bad", ["", "   ", "x" * 300])
def test_text_encoder_rejects_bad_text(text_encoder, bad: str) -> None:
    with pytest.raises(BackboneError):
        text_encoder.encode(bad)


# ---- sim backbone --------------------------------------------------------------------------


def test_sim_backbone_shapes(sim_backbone) -> None:
    rgb = _rgb(4, 64)
    out = sim_backbone(rgb, "the red mug")
    assert out.memory.shape == (4, 64, 256) and out.grid_hw == (8, 8)
    assert out.pixel_embed.shape == (4, 32, 32, 32)
    assert out.mask_logits.shape == (4, 32, 32) and out.presence_logit.shape == ()
    assert out.text_tokens.ndim == 2 and out.text_tokens.shape[1] == 256
    assert out.text_padding_mask.shape == out.text_tokens.shape[:1]
    assert out.image_hw == (64, 64)
    assert 0.3e6 < count_parameters(sim_backbone.net) < 2.0e6


def test_text_conditioning_changes_output(sim_backbone) -> None:
    feats = sim_backbone.encode_images(_rgb(2, 64))
    a = sim_backbone.condition(feats, sim_backbone.encode_text("red mug").select(0))
    b = sim_backbone.condition(feats, sim_backbone.encode_text("green banana").select(0))
    for field in ("mask_logits", "memory", "pixel_embed"):
        x, y = getattr(a, field), getattr(b, field)
        assert (x - y).abs().max() > 0.02 * x.std(), field
    again = sim_backbone.condition(feats, sim_backbone.encode_text("red mug").select(0))
    torch.testing.assert_close(a.memory, again.memory)


def test_mask_logits_alone_equal_the_whole_outputs(sim_backbone) -> None:
    feats = sim_backbone.encode_images(_rgb(3, 64, seed=2))
    for phrase in ("red mug", "a box"):
        text = sim_backbone.encode_text(phrase).select(0)
        want = sim_backbone.condition(feats, text).mask_logits
        torch.testing.assert_close(sim_backbone.mask_logits(feats, text), want, rtol=0, atol=0)
    with pytest.raises(ValueError):
        sim_backbone.mask_logits(feats, sim_backbone.encode_text(["a", "b"]))


def test_image_features_are_cached_per_capture(sim_backbone, monkeypatch) -> None:
    rgb = _rgb(3, 64, seed=5)
    calls = []
    real = sim_backbone._encode_images
    monkeypatch.setattr(sim_backbone, "_encode_images", lambda x: calls.append(1) or real(x))
    f1 = sim_backbone.encode_images(rgb)
    sim_backbone(rgb, "a blue box")
    sim_backbone(rgb.copy(), "the cup")  # same content, new array: still cached
    assert len(calls) == 1 and sim_backbone.encode_images(rgb) is f1
    sim_backbone.encode_images(_rgb(3, 64, seed=6))
    assert len(calls) == 2


def test_sim_backbone_forward_backward() -> None:
    torch.manual_seed(0)
    net = SimBackboneNet(SimBackboneConfig()).train()
    images = torch.rand(2, 3, 32, 48)
    text = torch.randn(2, 384)
    target = (torch.rand(2, 16, 24) > 0.5).float()
    out = net(images, text)
    assert out.memory.shape == (2, 4 * 6, 256) and out.mask_logits.shape == (2, 16, 24)
    loss = torch.nn.functional.binary_cross_entropy_with_logits(out.mask_logits, target)
    loss = loss + out.memory.pow(2).mean() + out.presence_logit.pow(2).mean()
    loss.backward()
    for name in ("enc1.0.0.weight", "dec2.0.weight", "film_mlp.0.weight", "cond8.weight"):
        grad = net.get_parameter(name).grad
        assert grad is not None and grad.abs().sum() > 0, name
    with pytest.raises(ValueError, match="multiples of 8"):
        net(torch.rand(1, 3, 30, 32), text[:1])


def test_sim_backbone_checkpoint_round_trip(tmp_path, sim_backbone, text_encoder) -> None:
    path = save_checkpoint(sim_backbone.net, tmp_path / "sim.pt")
    loaded = SimBackbone(checkpoint=path, text_encoder=text_encoder)
    rgb = _rgb(2, 64, seed=2)
    torch.testing.assert_close(loaded(rgb, "mug").memory, sim_backbone(rgb, "mug").memory)
    other = SimBackbone(text_encoder=text_encoder, seed=1)
    assert (other(rgb, "mug").memory - sim_backbone(rgb, "mug").memory).abs().max() > 1e-3


def test_a_backbone_grown_by_a_context_stage_computes_what_it_did(tmp_path, text_encoder):
    torch.manual_seed(0)
    net = SimBackboneNet(SimBackboneConfig(aux_classes=4, aux_colors=3)).train()
    for _ in range(2):  # batch-norm statistics away from their initial values
        net(torch.rand(4, 3, 40, 48), torch.randn(1, 384))
    net.eval()
    grown = grow_context(net, 24).eval()
    assert grown.cfg.context_width == 24 and net.enc16 is None
    assert count_parameters(grown) > count_parameters(net)
    images, text = torch.rand(2, 3, 40, 48), torch.randn(1, 384)  # stride 8: 5 x 6 cells
    a, b = net(images, text), grown(images, text)
    torch.testing.assert_close(b.mask_logits, a.mask_logits)
    torch.testing.assert_close(b.memory, a.memory)
    # it trains: the zero projection gets a gradient, then the stage behind it does
    grown.train()
    opt = torch.optim.SGD(grown.parameters(), lr=0.1)
    for _ in range(2):
        opt.zero_grad()
        grown(images, text).mask_logits.pow(2).mean().backward()
        opt.step()
    assert grown.ctx16.weight.abs().sum() > 0 and grown.enc16[0][0].weight.grad.abs().sum() > 0
    # and it round-trips through a checkpoint with its new stage
    grown.eval()
    loaded = SimBackbone(checkpoint=save_checkpoint(grown, tmp_path / "g.pt"),
                         text_encoder=text_encoder)  # fmt: skip
    assert loaded.net.cfg.context_width == 24
    torch.testing.assert_close(
        loaded.net(images, text).mask_logits, grown(images, text).mask_logits
    )
    with pytest.raises(ValueError, match="already has"):
        grow_context(grown, 24)
    with pytest.raises(ValueError, match="context_width"):
        SimBackboneConfig(context_width=-1)


def test_sim_backbone_rejects_bad_images(sim_backbone) -> None:
    with pytest.raises(BackboneError, match="multiple of 8"):
        sim_backbone.encode_images(_rgb(2, 60))
    with pytest.raises(BackboneError, match="uint8"):
        sim_backbone.encode_images(np.zeros((2, 64, 64, 3), np.float32))


def test_sim_backbone_is_fast_enough_for_interactive_use(sim_backbone) -> None:
    # A loose sanity bound (the benchmark measures the real number): 4 views at 128 px.
    rgb = _rgb(4, 128, seed=3)
    text = sim_backbone.encode_text("mug").select(0)
    sim_backbone.condition(sim_backbone._encode_images(rgb), text)
    t0 = time.perf_counter()
    sim_backbone.condition(sim_backbone._encode_images(rgb), text)
    assert time.perf_counter() - t0 < 2.0


def test_backbone_registry() -> None:
    assert {"sim", "sam3"} <= set(BACKBONES)
    assert backbone_class("sim") is SimBackbone
    with pytest.raises(UnknownBackboneError, match="sim"):
        build_backbone("clip")


# ---- SAM3 adapter (random weights, small config) ---------------------------------------------

needs_sam3 = pytest.mark.skipif(
    importlib.util.find_spec("transformers") is None, reason="transformers not installed"
)


@pytest.fixture(scope="module")
def small_sam3():
    pytest.importorskip("transformers")
    from transformers import Sam3Model

    from perception.backbones.sam3 import Sam3Backbone, hash_tokenizer, small_sam3_config

    torch.manual_seed(0)
    return Sam3Backbone(model=Sam3Model(small_sam3_config()), tokenizer=hash_tokenizer())


@needs_sam3
@pytest.mark.heavy
@pytest.mark.slow
def test_sam3_adapter_random_small_config(small_sam3) -> None:
    rgb = _rgb(2, 96, seed=4)
    feats = small_sam3.encode_images(rgb)
    assert feats.grid_hw == (8, 8) and feats.tensors["fpn0"].shape == (2, 256, 32, 32)
    out = small_sam3.condition(feats, small_sam3.encode_text("the red mug").select(0))
    assert out.memory.shape == (2, 64, 256)
    assert out.pixel_embed.shape == (2, 256, 32, 32) and out.mask_logits.shape == (2, 32, 32)
    assert out.text_tokens.shape == (5, 256)  # start + 3 words + end, padding dropped
    for t in (out.memory, out.pixel_embed, out.mask_logits, out.presence_logit):
        assert torch.isfinite(t).all()
    text = small_sam3.encode_text("the red mug").select(0)
    assert torch.equal(small_sam3.mask_logits(feats, text), out.mask_logits)  # the base's
    other = small_sam3(rgb, "a green banana")  # cached image features, new text
    assert (other.memory - out.memory).abs().max() > 1e-4
    assert small_sam3.encode_images(rgb) is feats


def test_sam3_needs_local_weights_without_download() -> None:
    pytest.importorskip("transformers")
    from perception.backbones.sam3 import Sam3Backbone

    with pytest.raises(BackboneError, match="allow_download"):
        Sam3Backbone(weights="facebook/sam3")
    with pytest.raises(BackboneError, match="exactly one"):
        Sam3Backbone()
