"""Localizer: N views + one text query -> per-view masks and a metric 3D centroid.

Stages (each timed): geometry (provider), image encoder (backbone, cached per capture), text
conditioning, GASA decoder, 3D instances, spatial selection. Like SAM's predictor, everything
text-independent is cached per capture, so a second query costs only conditioning + decoder.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from perception.backbones import build_backbone
from perception.capture import Capture
from perception.capture_state import CaptureState, encode_capture
from perception.competition import class_maps, compete
from perception.decision import decide, locate_result
from perception.geometry import build_provider
from perception.geometry.free_space import FREE_SPACE_TOL_M
from perception.instances import InstanceConfig
from perception.keep_out import KEEP_OUT_MARGIN_M
from perception.language import LEXICON_MODES, Rewrite, build_lexicon
from perception.language.grammar import understand
from perception.language.objects import ObjectWords
from perception.language.parse import CommandParse, NotUnderstood, ObjectPhrase
from perception.modeling.build import decoder_backbone_file, load_decoder
from perception.phrase_proposal import propose_phrase
from perception.presence import INSTANCE_CONSENSUS, PresenceCalibration
from perception.proposals import Proposal, merge_proposals, present_proposals
from perception.recognition import RECOGNISED, object_proposal, read_instances, recognised
from perception.result import Instance, LocateResult, refused_result
from perception.size_prior import SizePrior
from perception.spatial.selection import SpatialConvention
from perception.spatial.vocabulary import QUALIFIER_INDEX
from perception.weights import WeightsError, backbone_kwargs, geometry_kwargs

CHECKPOINT_DIR = Path(__file__).parent / "checkpoints"
DEFAULT_BACKBONE_CKPT = CHECKPOINT_DIR / "sim_backbone.pt"
DEFAULT_DECODER_CKPT = CHECKPOINT_DIR / "gasa_decoder.pt"
# The shipped default runs the trained backbone with geometric instance splitting and
# selection, no decoder: on held-out scenes it measured better than the trained GASA decoder
# (perception/checkpoints/eval_*.md, issue-6 benchmark). decoder="gasa" runs the paper's model.
DEFAULT_DECODER = "none"


CLASS_SCORES = ("classifier", "maps")  # what the class competition reads (LocalizerConfig)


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
    class_margin (perception/competition.py): a pear asked for where only a yellow ball
    stands is refused, not the ball picked. A relation's reference that the competition
    would leave with no instance keeps its instances (the reference only orients the search;
    its presence already passed); the target has no such fallback. The margin is the
    smallest on a 0.05 grid that keeps >= 99.5% of present targets on training-range scenes
    of the rig (benchmarks/fit_class_margin.py): 0.05 for fixed cameras (--shift none:
    99.8%; at 0: 94.2%), and the wrist camera's too: what the competition drops there is kept
    (LocateResult.contested) and looked at again (manipulation.look_again), and on development
    seeds 0.05 beat the scan's fitted 0.15 and no competition; class_margin_by_rig: the margin
    for a capture's rig (``capture.meta["rig"]``), inf for none; size_prior: the competition
    adds the backbone's ``size_prior`` (perception/size_prior.py; when its checkpoint has one)
    by each candidate's measured extent; class_scores: what the competition reads of a
    candidate, "classifier" (the backbone's ``instance_classifier`` where it has one and it
    knows the target class: the class probabilities of each member mask's crop, averaged over
    the member views, "other" among them, perception/backbones/instance_classes.py) or
    "maps" (each class word's pixel map averaged over the member masks);
    free_space_tol_m: depth points another view sees past by more than this [m] are dropped
    before anything else reads the geometry (perception.geometry.free_space: a depth
    camera's flying pixels, an arm that moved between wrist views); 0 keeps every point;
    keep_out_margin_m: a view's points within this distance of its keep-out capsules (the
    robot's body, ``View.keep_out``) are dropped with them (perception.keep_out) [m];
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
    class_competition: bool = True
    class_margin: float = 0.05
    class_margin_by_rig: tuple[tuple[str, float], ...] = ()
    class_scores: str = "classifier"
    recognise: bool = True
    recognise_min_prob: float = 0.5
    size_prior: bool = True
    convention: SpatialConvention = field(default_factory=SpatialConvention)
    free_space_tol_m: float = FREE_SPACE_TOL_M
    keep_out_margin_m: float = KEEP_OUT_MARGIN_M
    upright: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if self.decoder not in ("gasa", "none"):
            raise ValueError(f"LocalizerConfig.decoder {self.decoder!r}; allowed: gasa, none")
        if self.presence_threshold is not None and not 0.0 < self.presence_threshold < 1.0:
            raise ValueError("LocalizerConfig.presence_threshold must be in (0, 1) or None")
        if not self.free_space_tol_m >= 0.0:
            raise ValueError("LocalizerConfig.free_space_tol_m must be >= 0 [m]")
        if not self.keep_out_margin_m >= 0.0:
            raise ValueError("LocalizerConfig.keep_out_margin_m must be >= 0 [m]")
        if self.class_scores not in CLASS_SCORES:
            raise ValueError(
                f"LocalizerConfig.class_scores {self.class_scores!r}; allowed: {CLASS_SCORES}"
            )
        if self.lexicon not in LEXICON_MODES:
            raise ValueError(f"LocalizerConfig.lexicon {self.lexicon!r}; allowed: {LEXICON_MODES}")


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
        self._state: CaptureState | None = None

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

    def set_capture(self, capture: Capture) -> CaptureState:
        """Run everything text-independent for ``capture`` once (cached by content)."""
        key = capture.content_key()
        if self._state is None or self._state.key != key:
            self._state = encode_capture(
                capture, key, self.geometry, self.backbone, self.decoder is not None,
                self.config.free_space_tol_m, self.config.upright, self.config.seed,
                self.config.keep_out_margin_m,
            )  # fmt: skip
        return self._state

    # ---- one phrase -> instances --------------------------------------------------------

    def _propose(
        self,
        state: CaptureState,
        phrase: str,
        qualifier_index: int,
        timings: dict,
        rewrite: bool = True,
    ) -> Proposal:
        """One phrase's Proposal (perception.phrase_proposal). rewrite: map unseen words
        through the lexicon first (phrases from a parse are already in the backbone's words)."""
        phrase = self.rewrite(phrase).phrase if rewrite else phrase
        return propose_phrase(state, phrase, self.backbone, self.decoder, self.calibration,
                              self.config.instances, qualifier_index, timings)  # fmt: skip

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

    def competition_size_prior(self) -> SizePrior | None:
        """The backbone's size prior where the config uses it (``LocalizerConfig.size_prior``)."""
        return getattr(self.backbone, "size_prior", None) if self.config.size_prior else None

    def class_margin_for(self, capture: Capture) -> float:
        """The class competition's margin for this capture's rig (``capture.meta["rig"]``)."""
        return dict(self.config.class_margin_by_rig).get(
            capture.meta.get("rig"), self.config.class_margin
        )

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

    @property
    def classifier(self):
        """The backbone's instance classifier where this Localizer reads it (``class_scores``
        "classifier", no decoder, a closed vocabulary), else None."""
        if self.config.class_scores == "maps" or self.decoder is not None or self.words.open:
            return None
        return getattr(self.backbone, "instance_classifier", None)

    def _class_maps(self, state: CaptureState) -> dict:
        if state.class_maps is None:
            state.class_maps = class_maps(
                self.backbone, state.image_feats, self.words.classes, state.geometry.hw,
                state.layout,
            )  # fmt: skip
        return state.class_maps

    def _recognise(self, state: CaptureState, phrase: ObjectPhrase, clf, timings: dict):
        """perception.recognition: the capture's objects as the classifier reads them (once
        per capture), those it names as the phrase -> a Proposal, or None."""
        t0 = time.perf_counter()
        if state.objects is None:
            self._class_maps(state)
            objs = object_proposal(state, self.config.instances)
            thr = self.config.instances.mask_threshold
            readings = read_instances(objs.instances, objs.probs, state.rgb, state.geometry,
                                      clf, thr, state.turns)  # fmt: skip
            state.objects = (objs, readings)
        objs, readings = state.objects
        found = recognised(objs.instances, readings, phrase.head, phrase.colour,
                           self.config.recognise_min_prob)  # fmt: skip
        timings["recognition"] = timings.get("recognition", 0.0) + time.perf_counter() - t0
        if not found:
            return None
        return objs._replace(instances=found, presence=found[0].score, found_by=RECOGNISED)

    def _propose_phrase(
        self,
        state: CaptureState,
        phrase: ObjectPhrase,
        qualifier_index: int,
        timings: dict,
        threshold: float | None,
        margin: float,
        reference: bool = False,
    ) -> Proposal:
        """One object phrase's instances; a generic head (or a word naming several classes)
        unites its classes' instances. With ``threshold``, a class whose own presence is below
        it adds no instances: by the calibrated rule it is not on the table, so its weak
        false positives must not become "the smallest thing". margin: the class
        competition's (``class_margin_for``; inf: none); reference: a relation's reference
        keeps its instances where the competition would drop them all."""
        phrases = self.backbone_phrases(phrase)
        props = [
            self._propose(state, p, qualifier_index, timings, rewrite=self.words.open)
            for p in phrases
        ]
        if len(props) > 1:
            props, labels = present_proposals(props, list(self.phrase_labels(phrase)), threshold)
            return merge_proposals(props, labels)
        prop = props[0]
        clf = self.classifier
        if (
            self.config.class_competition
            and math.isfinite(margin)
            and self.decoder is None
            and not self.words.open
            and phrase.head in self.words.classes
            and prop.instances  # nothing to drop: the class maps are not needed (yet)
        ):
            t0 = time.perf_counter()
            scores = None
            if clf is not None and phrase.head in clf.classes:
                readings = read_instances(prop.instances, prop.probs, state.rgb, state.geometry,
                                          clf, self.config.instances.mask_threshold,
                                          state.turns)  # fmt: skip
                scores = [r.classes for r in readings]
            consensus = self.calibration is not None and self.calibration.rule == INSTANCE_CONSENSUS
            kept = compete(prop, None if scores else self._class_maps(state), phrase.head,
                           self.config.instances.mask_threshold, margin, consensus,
                           self.competition_size_prior(), scores)  # fmt: skip
            prop = prop if reference and not kept.instances else kept
            timings["competition"] = timings.get("competition", 0.0) + time.perf_counter() - t0
        if (
            clf is not None
            and self.config.recognise
            and phrase.head in clf.classes
            and threshold is not None
            and (prop.presence < threshold or not prop.instances)
        ):
            found = self._recognise(state, phrase, clf, timings)
            prop = prop if found is None else found._replace(contested=prop.contested)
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
        margin = self.class_margin_for(capture)
        rank = parsed.target.rank
        qualifier_index = 0
        if self.config.decoder_qualifier and rank is not None:
            qualifier_index = QUALIFIER_INDEX.get(rank.criterion, 0)
        prop = self._propose_phrase(state, parsed.target, qualifier_index, timings, threshold,
                                    margin)  # fmt: skip
        targets, presence = prop.instances, prop.presence
        ref_lists: list[list[Instance]] = []
        ref_all: list[Instance] = []
        if parsed.relation is not None:
            seen: dict[ObjectPhrase, list[Instance]] = {}
            for ref in parsed.relation.references:
                if ref not in seen:
                    r = self._propose_phrase(
                        state, ref, 0, timings, threshold, margin, reference=True
                    )
                    ok = r.presence >= threshold or r.found_by == RECOGNISED
                    seen[ref] = r.instances if ok else []
                    ref_all += seen[ref]
                ref_lists.append(seen[ref])
        t0 = time.perf_counter()
        rule = "presence head" if self.calibration is None else self.calibration.rule
        if prop.found_by == RECOGNISED:  # its own rule: the classifier's probability
            rule, threshold = "instance classifier", self.config.recognise_min_prob
        decision = decide(
            parsed, targets, ref_lists, presence, threshold, rule,
            self.config.convention, self.config.ambiguity_margin,
            threshold if rule == INSTANCE_CONSENSUS else None,
        )  # fmt: skip
        timings["selection"] = time.perf_counter() - t0
        timings["total"] = time.perf_counter() - t_start
        refs = ref_lists[0] if ref_lists else []
        res = locate_result(
            text, parsed, state.geometry, decision, targets, refs, presence, prop.probs,
            prop.labels, self.config.instances.mask_threshold, timings, prop.contested,
        )  # fmt: skip
        return dataclasses.replace(res, proposal_probs=prop.model_probs) if keep_proposals else res
