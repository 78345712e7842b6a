"""Scene simulators for Experiment I (paper 5.1, Tables 4-7) and Experiment II (6.1, Table 11).

Relative locations follow eq. (2): the reference candidate pi_n ~ U{0..J-1} gets
l ~ N(mu, sd^2) (negatives redrawn) and theta ~ vM(nu_s, kappa_s); the other candidates get
l ~ U(0.1, 5.0) m and theta ~ U(0, 2 pi) (Fig. 7). Utterances put the location phrase into the
carrier patterns of Table 6. Everything is drawn from ``numpy.random.default_rng(seed)``, so the
same seed gives an identical file.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from .geometry import wrap_angle
from .schema import FORMAT, SceneSet, validate_scene_set

__all__ = ["ConceptSpec", "SimulationSpec", "simulate", "simulate_experiment1", "simulate_experiment2",
           "six_concepts_spec", "EXPERIMENT1", "EXPERIMENT2", "TABLE6_PATTERNS", "TABLE11_OBJECT_WORDS"]

SLOT = "***"

#: Table 6: the 19 utterance patterns; '***' is replaced by the location phrase.
TABLE6_PATTERNS: tuple[str, ...] = (
    "*** dane", "*** dayo", "*** desu", "*** niirune", "*** niiruyo", "*** niimasu", "*** nikimashita",
    "kokowa ***", "kokononamaewa ***", "konobashowa ***",
    "kokowa *** dane", "kokononamaewa *** dane", "konobashowa *** dane",
    "kokowa *** dayo", "kokononamaewa *** dayo", "konobashowa *** dayo",
    "kokowa *** desu", "kokononamaewa *** desu", "konobashowa *** desu",
)

#: Section 6.1 / Table 11: object words of the five categories, category id = index.
TABLE11_OBJECT_WORDS: tuple[str, ...] = ("terebi", "seNpuuki", "sukuriiN", "tsukue", "pasokoN")


class ConceptSpec(BaseModel):
    """One relative spatial concept (a row of Table 4): word, mean angle nu_s [deg], kappa_s."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    word: str
    mean_angle_deg: float
    kappa: float = Field(gt=0)


class SimulationSpec(BaseModel):
    """Everything a simulated data set needs (Tables 4-6; section 6.1 when ``object_words`` is set)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str
    concepts: tuple[ConceptSpec, ...] = Field(min_length=1)
    distance_mean: float = 1.0
    distance_sd: float = Field(0.20, gt=0)
    patterns: tuple[str, ...] = Field(min_length=1)
    per_concept: int = Field(19, ge=1)
    distractor_distance: tuple[float, float] = (0.1, 5.0)
    object_words: tuple[str, ...] | None = None          # Experiment II: category k <-> object_words[k]
    function_words: tuple[str, ...] = ("no", "yori")     # Table 11: "OBJ no LOC" / "OBJ yori LOC"

    @field_validator("patterns")
    @classmethod
    def _slot(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        for p in v:
            if p.count(SLOT) != 1:
                raise ValueError(f"pattern {p!r} must contain {SLOT!r} exactly once")
        return v

    @model_validator(mode="after")
    def _ranges(self) -> "SimulationSpec":
        lo, hi = self.distractor_distance
        if not 0 <= lo < hi:
            raise ValueError(f"distractor_distance must satisfy 0 <= low < high, got {self.distractor_distance}")
        return self


EXPERIMENT1 = SimulationSpec(
    name="experiment1",
    concepts=(ConceptSpec(word="mae", mean_angle_deg=0, kappa=14),
              ConceptSpec(word="ushiro", mean_angle_deg=90, kappa=14),
              ConceptSpec(word="migi", mean_angle_deg=180, kappa=14),
              ConceptSpec(word="hidari", mean_angle_deg=270, kappa=14)),
    distance_mean=1.0, distance_sd=0.20, patterns=TABLE6_PATTERNS, per_concept=19)
"""Experiment I (Tables 4-6): 4 concepts x 19 utterances = 76 scenes."""

EXPERIMENT2 = EXPERIMENT1.model_copy(update={"name": "experiment2", "object_words": TABLE11_OBJECT_WORDS})
"""Experiment II (section 6.1, Table 11): Experiment I plus object words and categories."""


def six_concepts_spec() -> SimulationSpec:
    """Six concepts 60 degrees apart with made-up words and a made-up carrier language (CRP test)."""
    words = ("boku", "tesa", "ragomi", "fenu", "kiruta", "sopa")
    patterns = ("*** velu", "*** tonasi", "pirano ***", "pirano *** velu",
                "mekuso ***", "mekuso *** tonasi", "*** hamire")
    return SimulationSpec(
        name="six_concepts",
        concepts=tuple(ConceptSpec(word=w, mean_angle_deg=60 * k, kappa=14) for k, w in enumerate(words)),
        patterns=patterns, per_concept=19)


def _reference_distance(rng: np.random.Generator, spec: SimulationSpec) -> float:
    """l ~ N(mu, sd^2) of eq. (2) / Table 4, redrawn while negative."""
    while True:
        d = rng.normal(spec.distance_mean, spec.distance_sd)
        if d >= 0:
            return float(d)


def _pattern_plan(rng: np.random.Generator, spec: SimulationSpec) -> list[tuple[int, int]]:
    """(concept, pattern) per scene: every pattern used equally often per concept, order shuffled."""
    plan = [(s, int(p)) for s in range(len(spec.concepts))
            for p in np.resize(rng.permutation(len(spec.patterns)), spec.per_concept)]
    return [plan[i] for i in rng.permutation(len(plan))]


def _scene(rng: np.random.Generator, spec: SimulationSpec, n_candidates: int, concept: int, pattern: int) -> dict:
    c = spec.concepts[concept]
    ref = int(rng.integers(n_candidates))
    lo, hi = spec.distractor_distance
    cands = [{"distance": float(rng.uniform(lo, hi)), "angle": float(rng.uniform(0, 2 * math.pi))}
             for _ in range(n_candidates)]
    cands[ref] = {"distance": _reference_distance(rng, spec),
                  "angle": float(wrap_angle(rng.vonmises(math.radians(c.mean_angle_deg), c.kappa)))}
    phrase, truth = c.word, {"concept": concept, "reference": ref, "location_word": c.word}
    if spec.object_words is not None:
        k = int(rng.integers(len(spec.object_words)))
        phrase = f"{spec.object_words[k]} {spec.function_words[int(rng.integers(len(spec.function_words)))]} {c.word}"
        for j, cand in enumerate(cands):
            cand["category"] = k if j == ref else int(rng.integers(len(spec.object_words)))
        truth["object_word"] = spec.object_words[k]
    return {"candidates": cands, "utterance": {"transcript": spec.patterns[pattern].replace(SLOT, phrase)},
            "truth": truth}


def simulate(spec: SimulationSpec, n_candidates: int, seed: int, per_concept: int | None = None) -> SceneSet:
    """Simulate len(concepts) * per_concept scenes with J = ``n_candidates`` (eq. 2, Tables 4-6)."""
    if isinstance(n_candidates, bool) or not isinstance(n_candidates, int) or n_candidates < 1:
        raise ValueError(f"n_candidates must be an int >= 1, got {n_candidates!r}")
    if per_concept is not None:
        spec = spec.model_copy(update={"per_concept": int(per_concept)})
    rng = np.random.default_rng(seed)
    scenes = []
    for n, (s, p) in enumerate(_pattern_plan(rng, spec)):
        scenes.append({"id": f"s{n:03d}", **_scene(rng, spec, n_candidates, s, p)})
    meta = {"generator": "rescam.scenes.simulate", "seed": int(seed), "n_candidates": n_candidates,
            "spec": spec.model_dump(mode="json")}
    return validate_scene_set({"format": FORMAT, "meta": meta, "scenes": scenes})


def simulate_experiment1(n_candidates: int, seed: int, per_concept: int = 19) -> SceneSet:
    """Experiment I (section 5.1, Tables 4-6): 76 scenes for the default 19 per concept."""
    return simulate(EXPERIMENT1, n_candidates, seed, per_concept)


def simulate_experiment2(n_candidates: int, seed: int, per_concept: int = 19) -> SceneSet:
    """Experiment II (section 6.1, Table 11): 'OBJ no|yori LOC' in Table 6 patterns, 5 categories."""
    return simulate(EXPERIMENT2, n_candidates, seed, per_concept)
