"""Localizer: N views + one text query -> per-view masks and a metric 3D centroid.

Stages (each timed): geometry (provider), image encoder (backbone, cached per capture), text
conditioning, GASA decoder, 3D instances, spatial selection. Like SAM's predictor, everything
text-independent is cached per capture, so a second query costs only conditioning + decoder.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from perception.backbones import build_backbone
from perception.backbones.base import ImageFeatures
from perception.capture import Capture, CaptureError
from perception.centroid import Plane, fit_support_plane
from perception.competition import class_maps, compete
from perception.decision import decide, locate_result
from perception.geometry import build_provider
from perception.geometry.base import SceneGeometry
from perception.geometry.free_space import FREE_SPACE_TOL_M, without_free_space
from perception.instances import InstanceConfig, build_instances
from perception.language import LEXICON_MODES, Rewrite, build_lexicon
from perception.language.grammar import understand
from perception.language.objects import ObjectWords
from perception.language.parse import CommandParse, NotUnderstood, ObjectPhrase
from perception.modeling.build import decoder_backbone_file, load_decoder
from perception.modeling.pixel_inputs import cell_centres, pixel_input_mode, pixel_inputs
from perception.modeling.world_pe import token_positions
from perception.presence import (
    INSTANCE_CONSENSUS,
    INSTANCE_RULES,
    PresenceCalibration,
    backbone_presence,
    decoder_presence,
)
from perception.proposals import (
    Proposal,
    merge_proposals,
    present_proposals,
    split_components,
    split_queries,
)
from perception.result import Instance, LocateResult, refused_result
from perception.spatial.selection import SpatialConvention
from perception.spatial.vocabulary import QUALIFIER_INDEX
from perception.upright import Layout, crop_grid, plan_layout, turn_back, turn_images, upright_turns
from perception.weights import WeightsError, backbone_kwargs, geometry_kwargs

if TYPE_CHECKING:
    import torch

CHECKPOINT_DIR = Path(__file__).parent / "checkpoints"
DEFAULT_BACKBONE_CKPT = CHECKPOINT_DIR / "sim_backbone.pt"
DEFAULT_DECODER_CKPT = CHECKPOINT_DIR / "gasa_decoder.pt"
# The shipped default runs the trained backbone with geometric instance splitting and
# selection, no decoder: on held-out scenes it measured better than the trained GASA decoder
# (perception/checkpoints/eval_*.md, issue-6 benchmark). decoder="gasa" runs the paper's model.
DEFAULT_DECODER = "none"


@dataclass(frozen=True)
class LocalizerConfig:
    """backbone / geometry: registry names; backbone_weights / decoder_checkpoint: local paths
    (None = the shipped default if present, else random init; SAM3 needs weights);
    geometry_weights / geometry_preset: a DA3 checkpoint and its model size (perception.weights);
    decoder: 'gasa' or 'none' (backbone alone, the "SAM3 alone"
    row; the shipped default, see DEFAULT_DECODER); presence_threshold: below it the object is
    absent (None: the threshold calibrated into the decoder's checkpoint, or without a decoder
    into the backbone's, for the capture's rig where one was calibrated, else 0.5 on the
    presence head);
    ambiguity_margin: a runner-up instance within this score of the best makes a plain query
    ambiguous; lexicon: how words the backbone was not trained on reach it
    (perception.language.build_lexicon: 'auto' / 'wordnet' map them by WordNet, 'none' not);
    decoder_qualifier: also condition the decoder on the parsed qualifier (its training
    augmentation did). Off by default: geometric selection applies the qualifier over the
    decoder's candidates, and a decoder that already narrowed them to its own pick of the
    qualified object leaves that second pass one candidate (measured worse on training
    scenes, perception/training/README.md); class_competition: without a decoder, drop a
    candidate another trained class word explains better than its own by more than
    class_margin (perception/competition.py; off: at margin 0 it measured 2.5 points worse on
    the wrist rig, absent targets better, true cans dropped, perception/training/README.md);
    free_space_tol_m: depth points another view sees past by more than this [m] are dropped
    before anything else reads the geometry (perception.geometry.free_space: a depth
    camera's flying pixels, an arm that moved between wrist views); 0 keeps every point;
    upright: each view is encoded turned by quarter turns so that the support plane's down
    points down its image, and the backbone's outputs turned back (perception/upright.py: a
    wrist camera's roll put views on their side or upside down)."""

    backbone: str = "sim"
    backbone_weights: str | None = None
    decoder: str = DEFAULT_DECODER
    decoder_checkpoint: str | None = None
    decoder_config: str = "sim"
    geometry: str = "calibrated"
    geometry_weights: str | None = None
    geometry_preset: str | None = None
    presence_threshold: float | None = None
    ambiguity_margin: float = 0.1
    lexicon: str = "auto"
    instances: InstanceConfig = field(default_factory=InstanceConfig)
    decoder_qualifier: bool = False
    class_competition: bool = False
    class_margin: float = 0.0
    convention: SpatialConvention = field(default_factory=SpatialConvention)
    free_space_tol_m: float = FREE_SPACE_TOL_M
    upright: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if self.decoder not in ("gasa", "none"):
            raise ValueError(f"LocalizerConfig.decoder {self.decoder!r}; allowed: gasa, none")
        if self.presence_threshold is not None and not 0.0 < self.presence_threshold < 1.0:
            raise ValueError("LocalizerConfig.presence_threshold must be in (0, 1) or None")
        if not self.free_space_tol_m >= 0.0:
            raise ValueError("LocalizerConfig.free_space_tol_m must be >= 0 [m]")
        if self.lexicon not in LEXICON_MODES:
            raise ValueError(f"LocalizerConfig.lexicon {self.lexicon!r}; allowed: {LEXICON_MODES}")


@dataclass
class _CaptureState:
    """Everything text-independent of one capture (cached by content)."""

    key: str
    geometry: SceneGeometry
    image_feats: ImageFeatures
    plane: Plane | None
    points_m: np.ndarray  # (N, H, W, 3) geometry points with NaN as 0 [m]
    positions: torch.Tensor | None = None  # (1, N, L, 3) [m] token positions
    position_valid: torch.Tensor | None = None  # (1, N, L) bool
    position_encoding: torch.Tensor | None = None
    pixel_points: torch.Tensor | None = None  # (N, H, W, 3) [m], full resolution
    pixel_valid: torch.Tensor | None = None  # (N, H, W) bool
    timings_s: dict = field(default_factory=dict)
    class_maps: dict | None = None  # trained class word -> (N, H, W) its probability
    layout: Layout | None = None  # how the views were turned for the backbone (upright)

    @property
    def turns(self) -> tuple[int, ...]:
        """Per view, the quarter turns it was encoded at."""
        return () if self.layout is None else self.layout.turns


class Localizer:
    """Built from parts (injected) or from a LocalizerConfig with ``Localizer.from_config``.
    lexicon: rewrites object phrases into the backbone's trained words; None: built by
    ``config.lexicon`` from ``backbone.vocabulary`` (no lexicon for an open-vocabulary
    backbone or with lexicon="none")."""

    def __init__(
        self, backbone, decoder, geometry, config: LocalizerConfig = LocalizerConfig(), lexicon=None
    ):
        self.backbone = backbone
        self.decoder = decoder
        self.geometry = geometry
        self.config = config
        self._lexicon = lexicon
        self._lexicon_built = lexicon is not None
        vocabulary = getattr(backbone, "vocabulary", None)
        if not vocabulary and lexicon is not None:  # the injected lexicon's concepts
            vocabulary = {
                k: {c: list(lexicon.concepts[c]) for c, kind in lexicon.kinds.items() if kind == k}
                for k in set(lexicon.kinds.values())
            }
        # the command grammar's object words: the backbone's trained words, WordNet for others
        # (consulted only when a command has a word outside them), or any noun for an
        # open-vocabulary backbone
        self.words = ObjectWords(vocabulary, lambda: self.lexicon, open_vocabulary=not vocabulary)
        self._state: _CaptureState | None = None

    @property
    def lexicon(self):
        """The WordNet lexicon (built on first use: a command in trained words never needs it)."""
        if not self._lexicon_built:
            vocabulary = getattr(self.backbone, "vocabulary", None)
            self._lexicon = build_lexicon(vocabulary, self.config.lexicon)
            self._lexicon_built = True
        return self._lexicon

    @classmethod
    def from_config(cls, config: LocalizerConfig = LocalizerConfig()) -> Localizer:
        """Raises perception.weights.WeightsError (one line) for bad weights, before building."""
        decoder, ckpt = None, None
        if config.decoder == "gasa":
            ckpt = config.decoder_checkpoint
            if ckpt is None and DEFAULT_DECODER_CKPT.exists():
                ckpt = str(DEFAULT_DECODER_CKPT)
            decoder = load_decoder(ckpt, config.decoder_config, config.seed)
            trained_on = decoder.backbone_name
            if trained_on is not None and trained_on != config.backbone:
                raise WeightsError(
                    f"decoder {ckpt} was trained on {trained_on} features, the backbone is "
                    f"{config.backbone}: pass --backbone {trained_on} or a decoder trained on it"
                )
        bb_weights = config.backbone_weights
        if bb_weights is None and ckpt is not None:
            try:  # a decoder with the backbone it was trained on, where it names one
                own = decoder_backbone_file(ckpt, decoder)
            except FileNotFoundError as e:
                raise WeightsError(str(e)) from None
            bb_weights = None if own is None else str(own)
        if bb_weights is None and config.backbone == "sim" and DEFAULT_BACKBONE_CKPT.exists():
            bb_weights = str(DEFAULT_BACKBONE_CKPT)
        bb_kwargs = backbone_kwargs(config.backbone, bb_weights)
        geo_kwargs = geometry_kwargs(
            config.geometry, config.geometry_weights, config.geometry_preset
        )
        backbone = build_backbone(config.backbone, **bb_kwargs)
        return cls(backbone, decoder, build_provider(config.geometry, **geo_kwargs), config)

    def fit_capture(self, capture: Capture) -> Capture:
        """The capture at the backbone's trained image size (downscaled, K scaled) when it has
        one and the views are larger; else unchanged. Masks then come at that size."""
        side = getattr(self.backbone, "trained_side_px", None)
        return capture if side is None else capture.fit(side)

    def prepare(self) -> None:
        """Load what loads lazily (DA3's network and weights) now, so a weights problem is
        raised before a robot moves rather than at the first capture."""
        prepare = getattr(self.geometry, "prepare", None)
        if prepare is not None:
            prepare()

    # ---- per-capture cache -------------------------------------------------------------

    def set_capture(self, capture: Capture) -> _CaptureState:
        """Run everything text-independent for ``capture`` once (cached by content)."""
        key = capture.content_key()
        if self._state is not None and self._state.key == key:
            return self._state
        import torch

        hw = {v.hw for v in capture.views}
        if len(hw) != 1:
            raise CaptureError(f"all views must share one size; got {sorted(hw)}")
        t0 = time.perf_counter()
        geo = without_free_space(self.geometry.estimate(capture), self.config.free_space_tol_m)
        pts = geo.points_world[geo.valid]
        rng = np.random.default_rng(self.config.seed)
        sub = pts[rng.choice(len(pts), min(len(pts), 6000), replace=False)] if len(pts) else pts
        plane = fit_support_plane(sub, rng, viewpoints_m=geo.T_world_cam[:, :3, 3])
        turns = (0,) * geo.n_views
        if self.config.upright and plane is not None:
            turns = upright_turns(geo.T_world_cam, plane.normal)
        layout = plan_layout(turns, geo.hw)
        t1 = time.perf_counter()
        rgb = np.stack([v.rgb for v in capture.views])
        feats = self.backbone.encode_images(turn_images(rgb, layout))
        t2 = time.perf_counter()
        state = _CaptureState(key, geo, feats, plane, np.nan_to_num(geo.points_world, nan=0.0))
        state.layout = layout
        if self.decoder is not None:
            depth = torch.from_numpy(np.nan_to_num(geo.depth_m, nan=0.0)).float()[None]
            K = torch.from_numpy(geo.K).float()[None]
            T = torch.from_numpy(geo.T_world_cam).float()[None]
            pos, ok = token_positions(depth, K, T, crop_grid(feats.grid_hw, layout))
            state.positions, state.position_valid = pos, ok
            # full-resolution points for decoders with positional pixel channels
            state.pixel_points = torch.from_numpy(state.points_m)
            state.pixel_valid = torch.from_numpy(geo.valid)
        t3 = time.perf_counter()
        state.timings_s = {"geometry": t1 - t0, "image_encoder": t2 - t1, "positions": t3 - t2}
        self._state = state
        return state

    # ---- one phrase -> instances --------------------------------------------------------

    def _propose(
        self,
        state: _CaptureState,
        phrase: str,
        qualifier_index: int,
        timings: dict,
        rewrite: bool = True,
    ):
        """Run text conditioning + decoder for one phrase: the fields of ``Proposal``.
        rewrite: map unseen words through the lexicon first (phrases from a parse are already
        in the backbone's words)."""
        import torch
        import torch.nn.functional as F

        t0 = time.perf_counter()
        phrase = self.rewrite(phrase).phrase if rewrite else phrase
        text = self.backbone.encode_text(phrase).select(0)
        out = turn_back(self.backbone.condition(state.image_feats, text), state.layout,
                        state.image_feats.grid_hw)  # fmt: skip
        t1 = time.perf_counter()
        H, W = state.geometry.hw
        with torch.inference_mode():
            if self.decoder is None:  # backbone alone: one semantic mask per view
                logits = out.mask_logits[:, None]  # (N, 1, h, w)
                scores = None
            else:
                dec = self.decoder(
                    memory=out.memory[None],
                    positions=state.positions,
                    text=out.text_tokens[None],
                    pixel_embeddings=self._pixel_inputs(state, out)[None],
                    qualifier_index=torch.tensor([qualifier_index]),
                    position_valid=state.position_valid,
                    text_padding_mask=out.text_padding_mask[None],
                    position_encoding=state.position_encoding,
                )
                logits = dec.mask_logits[0]  # (N, Q, h, w)
                if not self._reads_instances:
                    presence = decoder_presence(
                        self.calibration, dec.presence_logit[0], dec.scores[0], out
                    )
                scores = torch.sigmoid(dec.scores[0])
            probs = torch.sigmoid(F.interpolate(logits.float(), size=(H, W), mode="bilinear"))
        probs = model_probs = probs.numpy()
        geo, pts, ic = state.geometry, state.points_m, self.config.instances
        if scores is None:  # instances are the semantic mask's connected components
            view_presence = torch.sigmoid(out.mask_logits.flatten(1).amax(1).float()).numpy()
            probs, scores = split_components(
                probs, view_presence, ic.mask_threshold, ic.min_pixels,
                pts, geo.valid, ic.depth_gap_m,
            )  # fmt: skip
            model_probs = probs
        elif ic.split_queries:  # and a decoder's query masks into theirs
            probs, scores = split_queries(
                probs, scores.numpy(), ic.score_threshold, ic.mask_threshold, ic.min_pixels,
                pts, geo.valid, ic.depth_gap_m,
            )  # fmt: skip
        else:
            scores = scores.numpy()
        t2 = time.perf_counter()
        inst = build_instances(
            probs,
            scores,
            pts,
            geo.valid,
            state.plane,
            self.config.instances,
            np.asarray(geo.K),
            np.asarray(geo.T_world_cam),
        )
        if self.decoder is None or self._reads_instances:
            presence = backbone_presence(self.calibration, out, inst)
        t3 = time.perf_counter()
        for k, dt in (("text", t1 - t0), ("decoder", t2 - t1), ("instances", t3 - t2)):
            timings[k] = timings.get(k, 0.0) + dt
        return Proposal(inst, presence, probs, model_probs)

    @property
    def _reads_instances(self) -> bool:
        """Presence is read from the 3D instances (an instance rule), not from a part's
        outputs alone: the backbone's rule, or a decoder calibrated through the Localizer."""
        cal = self.calibration
        return cal is not None and cal.rule in INSTANCE_RULES

    @property
    def calibration(self) -> PresenceCalibration | None:
        """The presence calibration that applies: the decoder's, else the backbone's (each read
        from its checkpoint; None when uncalibrated)."""
        part = self.decoder if self.decoder is not None else self.backbone
        return part.presence

    @property
    def presence_threshold(self) -> float:
        if self.config.presence_threshold is not None:
            return self.config.presence_threshold
        return 0.5 if self.calibration is None else self.calibration.threshold

    def presence_threshold_for(self, capture: Capture) -> float:
        """The threshold for this capture: the config's, else the one calibrated for its rig
        (``capture.meta["rig"]``, e.g. "wrist": one camera moved through viewpoints sees objects
        less confidently than a fixed rig), else the calibrated default."""
        if self.config.presence_threshold is not None:
            return self.config.presence_threshold
        cal = self.calibration
        return 0.5 if cal is None else cal.threshold_for(capture.meta.get("rig"))

    def _pixel_inputs(self, state: _CaptureState, out):
        """The decoder's pixel embeddings (perception.modeling.pixel_inputs): the backbone's,
        plus (when the decoder was trained with them, per its pix_dim) the backbone mask prior
        and the positional channels at the embedding cells' centres."""
        pix = out.pixel_embed
        mode = pixel_input_mode(self.decoder.cfg.pix_dim, pix.shape[1])
        if not mode:
            return pix
        pts, ok = cell_centres(state.pixel_points, state.pixel_valid, tuple(pix.shape[-2:]))
        return pixel_inputs(pix, pts, ok, mode, out.mask_logits)

    # ---- public -------------------------------------------------------------------------

    def rewrite(self, phrase: str) -> Rewrite:
        """The phrase the backbone gets: unseen words mapped by the lexicon, if any."""
        return self.lexicon.rewrite(phrase) if self.lexicon is not None else Rewrite(phrase, ())

    def propose(self, capture: Capture, phrase: str, qualifier_index: int = 0) -> Proposal:
        """One object phrase (no spatial words) -> its instances and presence, no selection."""
        state = self.set_capture(capture)
        return self._propose(state, phrase, qualifier_index, {})

    def understand(self, text: str) -> CommandParse:
        """The typed parse of a command or object phrase in this backbone's words; raises
        NotUnderstood (with its code and words) for what must not be acted on."""
        return understand(text, self.words)

    def backbone_phrases(self, phrase: ObjectPhrase) -> list[str]:
        """What the backbone is asked for one object phrase: its object words as written, with
        the words it was not trained on read by the lexicon ("crimson cup" -> "red mug"; the
        words its training queries used, so its features are those it learnt); every class
        with the colour for a generic head ("the red one") and every class a shared word names
        ("the tin": can, canister); the words as written for an open vocabulary. One phrase
        per entry of ``self.phrase_labels(phrase)``."""
        if self.words.open:
            return [phrase.surface or "object"]
        if len(phrase.heads) == 1:
            return [self._trained_words(phrase.surface, phrase)]
        colour = phrase.colour_meaning
        word = "" if colour is None else self._trained_words(colour.word, phrase)
        return [" ".join(w for w in (word, c) if w) for c in self.phrase_labels(phrase)]

    def phrase_labels(self, phrase: ObjectPhrase) -> tuple[str, ...]:
        """The class each of ``backbone_phrases(phrase)`` asks for: the head's classes, or every
        class for a generic head."""
        if self.words.open or len(phrase.heads) == 1:
            return (phrase.head or "object",)
        return phrase.heads or self.words.classes

    def _trained_words(self, text: str, phrase: ObjectPhrase) -> str:
        """``text`` in the backbone's trained words: unchanged when the parse read every word
        as one (no WordNet needed), else through the lexicon."""
        for m in phrase.meanings:  # "the left one of the three cans": the trained "can"
            if m.plural and m.via.startswith("plural of "):
                text = " ".join(m.via[10:] if t == m.word else t for t in text.split())
        covered = {t for m in phrase.meanings for t in m.word.split()}
        if all(m.direct for m in phrase.meanings) and set(text.split()) <= covered:
            return text  # every word a trained one (no noun modifier): no WordNet needed
        return self.rewrite(text).phrase

    def _propose_phrase(
        self,
        state: _CaptureState,
        phrase: ObjectPhrase,
        qualifier_index: int,
        timings: dict,
        threshold: float | None = None,
    ) -> Proposal:
        """One object phrase's instances; a generic head (or a word naming several classes)
        unites its classes' instances. With ``threshold``, a class whose own presence is below
        it adds no instances: by the calibrated rule it is not on the table, so its weak
        false positives must not become "the smallest thing"."""
        phrases = self.backbone_phrases(phrase)
        props = [
            self._propose(state, p, qualifier_index, timings, rewrite=self.words.open)
            for p in phrases
        ]
        if len(props) > 1:
            props, labels = present_proposals(props, list(self.phrase_labels(phrase)), threshold)
            return merge_proposals(props, labels)
        prop = props[0]
        if (
            self.config.class_competition
            and self.decoder is None
            and not self.words.open
            and phrase.head in self.words.classes
        ):
            t0 = time.perf_counter()
            if state.class_maps is None:
                state.class_maps = class_maps(
                    self.backbone, state.image_feats, self.words.classes, state.geometry.hw,
                    state.layout,
                )  # fmt: skip
            consensus = self.calibration is not None and self.calibration.rule == INSTANCE_CONSENSUS
            prop = compete(prop, state.class_maps, phrase.head,
                           self.config.instances.mask_threshold, self.config.class_margin,
                           consensus)  # fmt: skip
            timings["competition"] = timings.get("competition", 0.0) + time.perf_counter() - t0
        return prop

    def locate(
        self, capture: Capture, query: str | CommandParse, keep_proposals: bool = False
    ) -> LocateResult:
        """Ground ``query`` in ``capture``: a CommandParse, or text (a command or an object
        phrase) parsed with ``understand``. A command that is not understood comes back with
        status ``not_understood`` and nothing located. keep_proposals: also return every target
        proposal's probability map (evaluation)."""
        t_start = time.perf_counter()
        if isinstance(query, CommandParse):
            parsed = query
        else:
            try:
                parsed = self.understand(query)
            except NotUnderstood as e:
                res = refused_result(str(query), e, capture)
                return dataclasses.replace(res, timings_s={"total": time.perf_counter() - t_start})
        text = parsed.text
        before = self._state
        state = self.set_capture(capture)
        timings = dict(state.timings_s) if state is not before else {}  # a new capture's stages
        threshold = self.presence_threshold_for(capture)
        rank = parsed.target.rank
        qualifier_index = 0
        if self.config.decoder_qualifier and rank is not None:
            qualifier_index = QUALIFIER_INDEX.get(rank.criterion, 0)
        targets, presence, probs, model_probs, labels = self._propose_phrase(
            state, parsed.target, qualifier_index, timings, threshold
        )
        ref_lists: list[list[Instance]] = []
        ref_all: list[Instance] = []
        if parsed.relation is not None:
            seen: dict[ObjectPhrase, list[Instance]] = {}
            for ref in parsed.relation.references:
                if ref not in seen:
                    r_inst, r_presence, *_ = self._propose_phrase(state, ref, 0, timings, threshold)
                    seen[ref] = r_inst if r_presence >= threshold else []
                    ref_all += seen[ref]
                ref_lists.append(seen[ref])
        t0 = time.perf_counter()
        rule = "presence head" if self.calibration is None else self.calibration.rule
        decision = decide(
            parsed, targets, ref_lists, presence, threshold, rule,
            self.config.convention, self.config.ambiguity_margin,
            threshold if rule == INSTANCE_CONSENSUS else None,
        )  # fmt: skip
        timings["selection"] = time.perf_counter() - t0
        timings["total"] = time.perf_counter() - t_start
        refs = ref_lists[0] if ref_lists else []
        res = locate_result(
            text, parsed, state.geometry, decision, targets, refs, presence, probs, labels,
            self.config.instances.mask_threshold, timings,
        )  # fmt: skip
        return dataclasses.replace(res, proposal_probs=model_probs) if keep_proposals else res
