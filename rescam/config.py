"""Configuration: hyperparameters (paper section 5.1, Table 8) and prior families, validated on load.

A config is a TOML file whose tables mirror :class:`RescamConfig`::

    [model]
    s_max = 10                      # truncation level of the CRP of eq. (8)
    distractor_max_distance = 5.0   # e of eq. (2)

    [priors.kappa]                  # eq. (6); swap the family here, not in code
    family = "lognormal"
    loc = 3.0
    scale = 0.3

Every field has the paper's default, so an empty file is the paper's setting. Errors are one line
that names the offending key (``priors.kappa.family: unknown prior family 'foo' ...``).
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpyro.distributions as dist
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

__all__ = ["ConfigError", "RescamConfig", "load_config", "config_to_toml", "setting"]


class ConfigError(ValueError):
    """A config value is missing, mistyped or impossible; the message names the key."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Real = Annotated[float, Field(allow_inf_nan=False)]


# --- positive-support prior families (kappa of eq. 6 is sampled by MH, so any of them works) ---
class LogNormalPrior(_Strict):
    family: Literal["lognormal"] = "lognormal"
    loc: Real = 3.0
    scale: PosFloat = 0.3

    def build(self) -> dist.Distribution:
        return dist.LogNormal(self.loc, self.scale)


class GammaPrior(_Strict):
    family: Literal["gamma"] = "gamma"
    concentration: PosFloat = 2.0
    rate: PosFloat = 0.1

    def build(self) -> dist.Distribution:
        return dist.Gamma(self.concentration, self.rate)


class InverseGammaPrior(_Strict):
    family: Literal["inverse_gamma"] = "inverse_gamma"
    concentration: PosFloat = 3.0
    rate: PosFloat = 40.0

    def build(self) -> dist.Distribution:
        return dist.InverseGamma(self.concentration, self.rate)


class HalfNormalPrior(_Strict):
    family: Literal["half_normal"] = "half_normal"
    scale: PosFloat = 30.0

    def build(self) -> dist.Distribution:
        return dist.HalfNormal(self.scale)


class ExponentialPrior(_Strict):
    family: Literal["exponential"] = "exponential"
    rate: PosFloat = 0.05

    def build(self) -> dist.Distribution:
        return dist.Exponential(self.rate)


KappaPrior = Annotated[
    Union[LogNormalPrior, GammaPrior, InverseGammaPrior, HalfNormalPrior, ExponentialPrior],
    Field(discriminator="family"),
]
KAPPA_FAMILIES = ("lognormal", "gamma", "inverse_gamma", "half_normal", "exponential")


class NormalGammaPrior(_Strict):
    """Eqs. (3)-(4): lam ~ Gamma(a0, b0) (rate b0), mu | lam ~ Normal(mu0, 1 / (lambda0 * lam))."""

    family: Literal["normal_gamma"] = "normal_gamma"
    mu0: Real = 0.0
    lambda0: PosFloat = 1.0
    a0: PosFloat = 1.0
    b0: PosFloat = 1.0


class VonMisesPrior(_Strict):
    """Eq. (5): nu_s ~ vM(nu0, kappa0); kappa0 = 0 is the uniform circle."""

    family: Literal["von_mises"] = "von_mises"
    loc: Real = 0.0
    concentration: NonNegFloat = 1.0


class CRPPrior(_Strict):
    """Eq. (8): C ~ CRP(alpha), truncated at model.s_max labelled tables."""

    family: Literal["crp"] = "crp"
    alpha: PosFloat = 1.0


class DirichletPartitionPrior(_Strict):
    """Finite alternative to eq. (8): C_n ~ Mult(w), w ~ Dir(concentration, ..., concentration) over
    s_max concepts, w integrated out. Used for the exact NUTS comparison; a prior swap like any other."""

    family: Literal["dirichlet"] = "dirichlet"
    concentration: PosFloat = 0.5


PartitionPrior = Annotated[Union[CRPPrior, DirichletPartitionPrior], Field(discriminator="family")]


class WordPriors(_Strict):
    """Eqs. (11)-(12): symmetric Dirichlet concentrations beta^R (location words) and beta^psi."""

    beta_R: PosFloat = 0.1
    beta_psi: PosFloat = 0.1


class ObjectPriors(_Strict):
    """ReSCAM+O (section 4.2; values of section 6.1): K object categories, alpha^O of eq. (19),
    beta^O of eq. (22), and omega of eq. (17): ``"one_hot"`` (omega_k = e_k, section 6.1: category k
    is recognised as k) or a positive number, the concentration of a symmetric Dirichlet prior on
    each omega_k (then omega is learned by its conjugate draw)."""

    categories: Annotated[int, Field(ge=1, le=1000)] = 5
    alpha_O: PosFloat = 1.0
    beta_O: PosFloat = 0.1
    omega: Union[Literal["one_hot"], PosFloat] = "one_hot"


class Priors(_Strict):
    @model_validator(mode="before")
    @classmethod
    def _default_families(cls, data: Any) -> Any:
        # A table that omits `family` keeps the default family (and only overrides its parameters).
        if isinstance(data, dict):
            data = dict(data)
            for key, default in (("kappa", "lognormal"), ("partition", "crp")):
                if isinstance(data.get(key), dict) and "family" not in data[key]:
                    data[key] = {"family": default, **data[key]}
        return data

    distance: NormalGammaPrior = NormalGammaPrior()
    nu: VonMisesPrior = VonMisesPrior()
    kappa: KappaPrior = LogNormalPrior()
    partition: PartitionPrior = CRPPrior()
    words: WordPriors = WordPriors()
    objects: ObjectPriors = ObjectPriors()     # ReSCAM+O only


class ModelSettings(_Strict):
    s_max: Annotated[int, Field(ge=1, le=1000)] = 10
    distractor_max_distance: PosFloat = 5.0  # e of eq. (2): non-reference distances ~ U(0, e)


class InferenceSettings(_Strict):
    """Table 8: burn-in 50, 100 iterations; several vectorised chains."""

    num_warmup: Annotated[int, Field(ge=0)] = 50
    num_samples: Annotated[int, Field(ge=1)] = 100
    num_chains: Annotated[int, Field(ge=1, le=64)] = 4
    kappa_mh_steps: Annotated[int, Field(ge=1, le=100)] = 5
    kappa_target_accept: Annotated[float, Field(gt=0, lt=1)] = 0.44
    kappa_init_step: PosFloat = 0.3
    warmup_fixed_distance_sweeps: Annotated[int, Field(ge=0)] = 10  # see ReSCAMGibbs._hold_distance
    # a chain's first partition C: a draw of eq. (8)'s CRP ("prior"), or every scene at a uniform one
    # of the model.s_max labels ("spread", overdispersed; inference/kernel.py::initial_partition)
    init_partition: Literal["prior", "spread"] = "prior"
    # ReSCAM+O only: start each sweep with the moves that exchange the word roles of all scenes at
    # once (location <-> object <-> concept-independent; inference/role_moves.py). Not in the paper.
    role_moves: bool = True
    seed: Annotated[int, Field(ge=0)] = 0


class EstimateSettings(_Strict):
    """Point estimate of the partition from the draws: ``vi`` (Wade & Ghahramani 2018, default) or
    ``dahl`` (Dahl 2006 least squares = Binder's loss, which keeps splinters seen in half the draws)."""

    partition: Literal["vi", "dahl"] = "vi"


class RecognizerSettings(_Strict):
    """The simulated phoneme recognizer (rescam.lexicon.recognizer; docs/recognition.md).

    ``per`` is the expected (S + D + I) / N of the 1-best phoneme sequence; ``density`` the expected
    number of competing arcs per lattice slot (1 = a single path)."""

    per: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.20
    density: Annotated[float, Field(ge=1, allow_inf_nan=False)] = 1.5
    insertion_share: Annotated[float, Field(ge=0, le=1)] = 0.2
    deletion_share: Annotated[float, Field(ge=0, le=1)] = 0.2
    correct_in_competitors: Annotated[float, Field(ge=0, le=1)] = 0.7
    best_cost_mean: PosFloat = 0.5
    margin_mean: PosFloat = 2.0
    correct_margin_mean: PosFloat = 1.0
    min_margin: PosFloat = 0.1
    seed_offset: Annotated[int, Field(ge=0)] = 1000  # recognizer streams: inference.seed + seed_offset

    @model_validator(mode="after")
    def _shares(self) -> "RecognizerSettings":
        if self.insertion_share + self.deletion_share > 1:
            raise ValueError("insertion_share + deletion_share must be <= 1 (the rest are substitutions)")
        return self


class RecognitionSettings(_Strict):
    """Recognition with a language model (rescam.lexicon.recognition, paper Sec. 3.3.1 and 3.3.4):
    paths rank by acoustic_scale * ac + lm_scale * lm + word_insertion_penalty per word."""

    acoustic_scale: PosFloat = 1.0
    lm_scale: NonNegFloat = 1.0
    word_insertion_penalty: Real = 0.0
    n_best: Annotated[int, Field(ge=1, le=1000)] = 10
    lm_order: Annotated[int, Field(ge=1, le=6)] = 3          # Table 8: class 3-gram
    smoothing: Literal["kneser_ney", "witten_bell"] = "kneser_ney"
    discount: Annotated[float, Field(gt=0, le=1)] = 0.75    # Kneser-Ney absolute discount
    emission_alpha: PosFloat = 0.1                           # class LM: added count per class member


class SegmentationSettings(_Strict):
    """Unsupervised word segmentation on lattices (rescam.lexicon.segmenter; docs/segmentation.md).

    Hierarchical Pitman-Yor word bigram over a Pitman-Yor unit bigram spelling model with a
    Poisson length prior; K independent chains give the K lists (Table 8: 10)."""

    lists: Annotated[int, Field(ge=1, le=100)] = 10
    units: Literal["syllable", "phoneme"] = "syllable"   # Sec. 3.3.1: syllable lattices
    phoneme_set: str = "japanese"       # japanese | english_cmu | path of a TOML phoneme set (lexicon/data)

    @field_validator("phoneme_set")
    @classmethod
    def _phoneme_set(cls, v: str) -> str:
        from rescam.lexicon.phonemes import BUILTIN_PHONEME_SETS

        if v not in BUILTIN_PHONEME_SETS and not Path(v).is_file():
            raise ValueError(f"{v!r} is neither a built-in set ({', '.join(BUILTIN_PHONEME_SETS)}) "
                             "nor a TOML file")
        return v
    max_units: Annotated[int, Field(ge=1, le=32)] = 8
    max_paths: Annotated[int, Field(ge=1)] = 24
    acoustic_scale: PosFloat = 1.0
    lm_scale: NonNegFloat = 0.0                  # weight of the lattice's LM scores (0: segmenter's LM only)
    sweeps: Annotated[int, Field(ge=1)] = 100
    warm_sweeps: Annotated[int, Field(ge=0)] = 10
    anneal_sweeps: Annotated[int, Field(ge=0)] = 0
    anneal_start: Annotated[float, Field(ge=1, allow_inf_nan=False)] = 2.0
    resample_hyper: bool = True                 # d, theta of every level (Teh's auxiliary variables)
    resample_length: bool = False               # lam too: off, see docs/segmentation.md
    discount_a: PosFloat = 1.0          # Beta(a, b) prior of every level's discount d
    discount_b: PosFloat = 1.0
    strength_shape: PosFloat = 10.0     # Gamma(shape, rate) prior of every level's strength theta
    strength_rate: PosFloat = 1.0       # (mean 10: see docs/segmentation.md, 'priors')
    # Gamma(shape, rate) prior of the word bigram's theta alone (level 0; not in the paper); unset:
    # strength_shape / strength_rate as every level. Tried against Experiment II's glue ('no hidari'
    # -> 'nohidari'), with no effect (docs/segmentation.md, "A separate prior for the bigram's strength")
    bigram_strength_shape: PosFloat | None = None
    bigram_strength_rate: PosFloat = 1.0
    length_mean: PosFloat = 3.0         # Poisson mean of (units - 1) of a new word
    length_shape: PosFloat = 50.0       # Gamma(shape, rate) prior of that mean (mean 5, sd 0.7)
    length_rate: PosFloat = 10.0
    eos_base: Annotated[float, Field(gt=0, lt=1)] = 0.1
    type_moves: Annotated[int, Field(ge=0)] = 20           # split/merge proposals per sweep (0: off)
    # block moves over mixed sites, w against w1 w2 wherever either stands (lexicon/block_moves.py;
    # not in the paper, off by default): proposals per sweep
    block_moves: Annotated[int, Field(ge=0)] = 0
    # The substitution channel (rescam.lexicon.channel; not in the paper, off by default): a segment may
    # stand for a word one unit away that the corpus says elsewhere, at weight channel_eps.
    channel_eps: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.0
    channel_variants: Annotated[int, Field(ge=1)] = 4       # intended words per segment, at most
    channel_min_utterances: Annotated[int, Field(ge=1)] = 3  # lattices an intended word must occur in
    channel_min_units: Annotated[int, Field(ge=1)] = 2      # shortest segment that may stand for another word
    # and a word one one-phoneme unit longer ('shiro' for 'ushiro'), when that word is in at least this
    # share of the segment's lattices (0: no deletions; needs channel_eps > 0)
    channel_deletion_share: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 0.0
    # spellings of at least this many units may also stand for a word two close units away, at
    # weight channel_eps ** 2 (0: never)
    channel_two_edit_units: Annotated[int, Field(ge=0)] = 0
    # and a word one one-phoneme unit shorter ('pasokooN' for 'pasokoN': an inserted phoneme), at
    # weight channel_eps, when that word is in more lattices (needs channel_eps > 0)
    channel_insertions: bool = False


class IterativeSettings(_Strict):
    """Algorithm 1 (section 3.3, Table 8; rescam.inference.iterative, docs/algorithm1.md).

    K lists = ``segmentation.lists``; n-gram length = ``recognition.lm_order``; burn-in and
    iterations of concept learning = ``inference.num_warmup`` / ``num_samples``."""

    iterations: Annotated[int, Field(ge=0, le=1000)] = 20     # G of Algorithm 1 (Table 8)
    chains: Annotated[int, Field(ge=1, le=64)] = 1            # MH chains per list in iterations 1..G
    final_chains: Annotated[int, Field(ge=1, le=64)] = 4      # chains of the final concept learning
    segmentation_lm_scale: NonNegFloat = 1.0   # weight of the lattice scores (acoustic + LM) in segmentation
    lattice_beam: Annotated[float, Field(gt=0)] = 15.0   # prune recognised word lattices to the paths
                                                         # within this many nats of the best (inf: keep all)
    vocab_bucket: Annotated[int, Field(ge=1)] = 64   # V padded up to a multiple (one compile per bucket)
    words_bucket: Annotated[int, Field(ge=1)] = 4    # T (words per utterance) padded likewise
    # step (iii)'s score of a list: "eq16" (the paper), or "types" / "plugin", two other readings
    # of the mutual information (inference/mutual_information.py; "types" ReSCAM only), or
    # "consensus": the list whose location (and object) words agree most with the other lists',
    # eq. (16) breaking ties (inference/consensus.py); none but "eq16" is in the paper
    selection: Literal["eq16", "types", "plugin", "consensus"] = "eq16"
    # "consensus" only: list j's weight in the agreement is proportional to exp(consensus_weight x
    # its eq. 16 score) (nats per nat); 0 weighs the lists equally
    consensus_weight: NonNegFloat = 0.0
    # the final recognition (Fig. 4C) with the segmenter's channel (segmentation.channel_*): a lattice
    # spelling one close unit from a widespread word of the selected list may be read as that word
    # (rescam.lexicon.channel.pronunciation_variants; not in the paper, off by default)
    final_channel: bool = False
    # the corpus of the final LM (Fig. 4C): "selected", the list selected at iteration G (the paper),
    # or "lists", all K lists of iteration G pooled, each with its own location and object words
    # (rescam.inference.iterative.pooled_corpus; not in the paper)
    final_lm: Literal["selected", "lists"] = "selected"
    # the final LM's corpus with each glued location word split ('no' + 'hidari' for 'nohidari'),
    # where the rest ('hidari') is a location word of the same concept and the affix ('no') stands
    # alone in at least this many utterances of each of two concepts (rescam.inference.glue; not in
    # the paper); 0: off
    final_unglue: Annotated[int, Field(ge=0)] = 0
    # where final_unglue counts the words that stand alone: "list", in each list by itself, or
    # "lists", in any of the K lists of the corpus; with "lists" the rest must also be the location
    # word of at least final_unglue scenes of the concept (rescam.inference.glue.split_glued)
    final_unglue_scope: Literal["list", "lists"] = "list"
    # > 0: the final LM's corpus with each list's object words cut in two joined ('paso koN' ->
    # 'pasokoN') and object words glued to a free word split ('tsukueno'), by the categories of C^O,
    # this many utterances (rescam.inference.glue.merge_split; not in the paper); 0: off
    final_object_words: Annotated[int, Field(ge=0)] = 0


class RescamConfig(_Strict):
    model: ModelSettings = ModelSettings()
    priors: Priors = Priors()
    inference: InferenceSettings = InferenceSettings()
    estimate: EstimateSettings = EstimateSettings()
    recognizer: RecognizerSettings = RecognizerSettings()
    recognition: RecognitionSettings = RecognitionSettings()
    segmentation: SegmentationSettings = SegmentationSettings()
    iterative: IterativeSettings = IterativeSettings()

    @model_validator(mode="after")
    def _final_channel_weight(self) -> "RescamConfig":
        if self.iterative.final_channel and self.segmentation.channel_eps == 0:
            raise ValueError("iterative.final_channel needs the channel's weight, segmentation.channel_eps > 0")
        if self.iterative.consensus_weight > 0 and self.iterative.selection != "consensus":
            raise ValueError("iterative.consensus_weight needs iterative.selection = 'consensus', got "
                             f"{self.iterative.selection!r}")
        if self.segmentation.channel_two_edit_units == 1:
            raise ValueError("segmentation.channel_two_edit_units: 0 (off) or at least 2 units, got 1")
        for key in ("channel_deletion_share", "channel_two_edit_units", "channel_insertions"):
            if getattr(self.segmentation, key) > 0 and self.segmentation.channel_eps == 0:
                raise ValueError(f"segmentation.{key} needs the channel's weight, segmentation.channel_eps > 0")
        return self


def _format_error(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"] if not _is_union_tag(p))
    msg = first["msg"]
    if first["type"] == "union_tag_invalid":
        tag = first.get("input", {}).get("family") if isinstance(first.get("input"), dict) else None
        families = KAPPA_FAMILIES if loc.startswith("priors.kappa") else _union_tags(first)
        msg = f"unknown prior family {tag!r} (choose from {', '.join(families)})"
        loc = f"{loc}.family"
    elif first["type"] == "extra_forbidden":
        msg = "unknown key"
    more = len(err.errors()) - 1
    tail = f" (and {more} more error{'s' if more > 1 else ''})" if more else ""
    return f"{source}: {loc}: {msg}{tail}"


def _is_union_tag(part: Any) -> bool:
    return isinstance(part, str) and part in KAPPA_FAMILIES + (
        "normal_gamma", "von_mises", "crp", "dirichlet"
    )


def _union_tags(error: dict) -> tuple[str, ...]:
    expected = error.get("ctx", {}).get("expected_tags", "")
    return tuple(t.strip(" '") for t in expected.split(","))


def config_from_dict(data: dict, source: str = "config") -> RescamConfig:
    """Validate a nested dict (as parsed from TOML) into a :class:`RescamConfig`."""
    try:
        return RescamConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format_error(err, source)) from None


def setting(item: str) -> tuple[str, Any]:
    """One ``KEY=VALUE`` string (a script's ``--set``; usable as an argparse ``type``) as (key,
    value); VALUE is read as JSON where it parses (``2.0``, ``true``, ``[1, 2]``), else kept as text."""
    if "=" not in item:
        raise ConfigError(f"--set: {item!r} is not KEY=VALUE")
    key, text = item.split("=", 1)
    try:
        return key, json.loads(text)
    except json.JSONDecodeError:
        return key, text


def load_config(path: str | Path | None = None, overrides: dict | None = None) -> RescamConfig:
    """Load a TOML config (None: the paper's defaults) and apply nested ``overrides``."""
    data: dict = {}
    source = "config"
    if path is not None:
        path = Path(path)
        source = str(path)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"{source}: file not found") from None
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{source}: invalid TOML: {err}") from None
    for dotted, value in (overrides or {}).items():
        node = data
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return config_from_dict(data, source)


def _toml_value(v: Any) -> str:
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float) and math.isfinite(v):
        return repr(v)
    return str(v)


def config_to_toml(cfg: RescamConfig) -> str:
    """The config actually used, as TOML that :func:`load_config` reads back to an equal config."""
    lines: list[str] = []

    def emit(prefix: str, node: dict) -> None:
        scalars = {k: v for k, v in node.items() if not isinstance(v, dict)}
        if scalars:
            lines.append(f"[{prefix}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
            lines.append("")
        for k, v in node.items():
            if isinstance(v, dict):
                emit(f"{prefix}.{k}" if prefix else k, v)

    emit("", cfg.model_dump(exclude_none=True))      # None: unset, the default
    return "\n".join(lines)
