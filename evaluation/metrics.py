"""Evaluation metrics of paper Sec. 5.2: ARI, PAR of location words, reference accuracy.

PAR follows Sec. 5.2 / Appendix A: for each TRUE concept, 25 relative locations are drawn from
its true distribution, the learned model names each by eq. (24), and the phoneme accuracy of
the chosen word against the true word is averaged over all test points.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from sklearn.metrics import adjusted_rand_score

from rescam.inference.estimate import PointEstimate, circular_mean, describe
from rescam.lexicon.phonemes import phoneme_accuracy


class TrueConcept(NamedTuple):
    """A true relative spatial concept (paper Table 4); distance fields default to Table 4."""

    word: str
    mean_angle: float          # radians, measured from +y (towards the robot), counter-clockwise
    kappa: float
    distance_mean: float | None = None
    distance_sd: float | None = None


def as_true_concept(spec: Any) -> TrueConcept:
    """Coerce a tuple ``(word, mean_angle_rad, kappa[, dist_mean, dist_sd])`` or any object with
    attributes ``word``, ``mean_angle_rad``/``mean_angle``/``nu`` and ``kappa`` to TrueConcept."""
    if isinstance(spec, TrueConcept):
        return spec
    if isinstance(spec, (tuple, list)):
        return TrueConcept(*spec)
    if isinstance(spec, dict):
        get = spec.get
    else:
        def get(name, default=None):
            return getattr(spec, name, default)
    angle = next((get(k) for k in ("mean_angle_rad", "mean_angle", "nu") if get(k) is not None),
                 None)
    if get("word") is None or angle is None or get("kappa") is None:
        raise TypeError(f"cannot read (word, mean angle, kappa) from {spec!r}")
    return TrueConcept(str(get("word")), float(angle), float(get("kappa")),
                       get("distance_mean"), get("distance_sd"))


def _masked(true, est) -> tuple[np.ndarray, np.ndarray]:
    """Drop positions where the truth is absent (-1), as in docs/contracts.md."""
    true, est = np.asarray(true).ravel(), np.asarray(est).ravel()
    if true.shape != est.shape:
        raise ValueError(f"truth has {true.shape[0]} entries, estimate {est.shape[0]}")
    keep = true >= 0
    if not keep.any():
        raise ValueError("no scene has a truth label (all -1)")
    return true[keep], est[keep]


def adjusted_rand(true, est) -> float:
    """Adjusted Rand index of the concept indices C_n (Sec. 5.2), scenes without truth ignored."""
    return float(adjusted_rand_score(*_masked(true, est)))


def reference_accuracy(true_ref, est_ref) -> float:
    """Fraction of scenes whose reference object pi_n is estimated correctly (Fig. 9C)."""
    t, e = _masked(true_ref, est_ref)
    return float(np.mean(t == e))


def n_concepts(estimate: PointEstimate) -> int:
    """Number of learned concepts S_hat."""
    return int(len(estimate.weights))


def sample_relative_locations(concept: TrueConcept, n: int, rng: np.random.Generator,
                              distance_mean: float = 1.0, distance_sd: float = 0.2):
    """Draw n (distance, angle) from a true concept: N(dist) x vM(angle) (eq. 2, Table 4)."""
    mean = concept.distance_mean if concept.distance_mean is not None else distance_mean
    sd = concept.distance_sd if concept.distance_sd is not None else distance_sd
    dist = rng.normal(mean, sd, size=n)
    ang = np.mod(rng.vonmises(concept.mean_angle, concept.kappa, size=n), 2.0 * np.pi)
    return dist, ang


def par_location_words(estimate: PointEstimate, true_concepts, distance_mean: float = 1.0,
                       distance_sd: float = 0.2, n_test: int = 25, seed: int = 0) -> dict:
    """PAR of location words (Sec. 5.2, eq. 24).

    Returns ``{"par": float, "par_by_word": {true word: mean accuracy},
    "chosen_words": {true word: [word chosen for each test point]}}``.
    """
    rng = np.random.default_rng(seed)
    by_word, chosen, scores = {}, {}, []
    for spec in map(as_true_concept, true_concepts):
        dist, ang = sample_relative_locations(spec, n_test, rng, distance_mean, distance_sd)
        words = describe(estimate, dist, ang)
        acc = [phoneme_accuracy(w, spec.word) for w in words]
        by_word[spec.word], chosen[spec.word] = float(np.mean(acc)), words
        scores.extend(acc)
    if not scores:
        raise ValueError("no true concepts given")
    return {"par": float(np.mean(scores)), "par_by_word": by_word, "chosen_words": chosen}


def oracle_estimate(true_concepts, distance_mean: float = 1.0, distance_sd: float = 0.2) -> PointEstimate:
    """The generating model as a :class:`PointEstimate` (one-hot phi on each true word, equal
    weights): scoring it with :func:`par_location_words` gives the PAR ceiling of a test set, since
    a test location drawn far into a neighbouring concept's sector is named by that concept even by
    the true model."""
    specs = [as_true_concept(c) for c in true_concepts]
    vocab = tuple(dict.fromkeys(c.word for c in specs))
    phi = np.zeros((len(specs), len(vocab)))
    phi[np.arange(len(specs)), [vocab.index(c.word) for c in specs]] = 1.0
    means = [c.distance_mean if c.distance_mean is not None else distance_mean for c in specs]
    sds = [c.distance_sd if c.distance_sd is not None else distance_sd for c in specs]
    k = len(specs)
    return PointEstimate(
        partition=np.zeros(0, int), reference=np.zeros(0, int), weights=np.full(k, 1.0 / k),
        mu=float(np.mean(means)), lam=float(1.0 / np.mean(sds) ** 2),
        nu=np.array([c.mean_angle for c in specs]), kappa=np.array([c.kappa for c in specs]),
        phi=phi, psi=np.full(len(vocab), 1.0 / len(vocab)), vocab=vocab,
    )


def kappa_from_resultant(r_bar: float) -> float:
    """Approximate inverse of A1(kappa) = I1/I0 (Best & Fisher 1981 / Fisher 1993)."""
    r = float(np.clip(r_bar, 0.0, 1.0 - 1e-12))
    if r < 0.53:
        return 2 * r + r ** 3 + 5 * r ** 5 / 6
    if r < 0.85:
        return -0.4 + 1.39 * r + 0.43 / (1 - r)
    return 1.0 / (r ** 3 - 4 * r ** 2 + 3 * r)


def true_concepts_from_truth(angle, distance, cand_mask, true_concept, true_reference,
                             true_location_word) -> list[TrueConcept]:
    """Empirical true concepts from truth labels, for data whose generating parameters are unknown.

    For each true concept label (>= 0), takes the (angle, distance) to the true reference of its
    scenes, and returns (most common true location word, circular mean angle, kappa by the
    A1-inverse approximation, distance mean, distance sd), ordered by concept label.
    """
    angle, distance = np.asarray(angle), np.asarray(distance)
    true_concept, true_reference = np.asarray(true_concept), np.asarray(true_reference)
    mask = np.ones(angle.shape, bool) if cand_mask is None else np.asarray(cand_mask, bool)
    n = np.arange(angle.shape[0])
    ok = (true_concept >= 0) & (true_reference >= 0)
    ok[ok] &= mask[n[ok], true_reference[ok]]
    out = []
    for s in np.unique(true_concept[ok]):
        rows = n[ok & (true_concept == s)]
        th, l = angle[rows, true_reference[rows]], distance[rows, true_reference[rows]]
        r_bar = np.hypot(np.mean(np.sin(th)), np.mean(np.cos(th)))
        names = [true_location_word[i] for i in rows if true_location_word[i]]
        word = max(set(names), key=names.count) if names else f"concept{s}"
        out.append(TrueConcept(word, float(circular_mean(th)), kappa_from_resultant(r_bar),
                               float(np.mean(l)), float(np.std(l, ddof=1) if len(l) > 1 else 0.0)))
    return out


def object_word_metrics(estimate: PointEstimate, true_object_words: dict[int, str]) -> dict:
    """Table 12: per recognised category o with a true object word, the word of eq. (25) and its
    phoneme accuracy. Returns ``object_words`` {true word: learned}, ``object_par_by_word`` and
    ``object_par`` (their mean)."""
    if estimate.object_table is None:
        raise ValueError("object words: the estimate has none (learn with ReSCAM+O)")
    learned = estimate.object_words
    words = {true: learned[o] for o, true in sorted(true_object_words.items())}
    by_word = {true: float(phoneme_accuracy(w, true)) for true, w in words.items()}
    return {"object_words": words, "object_par_by_word": by_word,
            "object_par": float(np.mean(list(by_word.values())))}


def true_object_words(category, true_reference, true_object_word) -> dict[int, str]:
    """{recognised category: true object word} from the scenes' truth (the reference object's
    category and the object word spoken about it), for scenes that have both."""
    out: dict[int, str] = {}
    for n, word in enumerate(true_object_word or ()):
        j = int(true_reference[n]) if true_reference is not None else -1
        if word is not None and j >= 0:
            out.setdefault(int(category[n, j]), word)
    return out


def metrics_dict(estimate: PointEstimate, true_concept=None, true_reference=None,
                 true_concepts=None, n_test: int = 25, seed: int = 0,
                 distance_mean: float = 1.0, distance_sd: float = 0.2, true_object_words=None) -> dict:
    """All metrics as a JSON-able dict.

    Always: ``n_concepts``, ``location_words`` (learned word per concept).  With truth:
    ``ari`` (needs ``true_concept``), ``reference_accuracy`` (``true_reference``), ``par`` and
    ``par_by_word`` (``true_concepts``); for a ReSCAM+O estimate with ``true_object_words``
    ({category: word}), ``object_words``, ``object_par_by_word`` and ``object_par`` (Table 12).
    Keys whose truth is not given are absent, not None.
    """
    out: dict = {"n_concepts": n_concepts(estimate),
                 "location_words": list(estimate.location_words)}
    if true_concept is not None and np.any(np.asarray(true_concept) >= 0):
        out["ari"] = adjusted_rand(true_concept, estimate.partition)
    if true_reference is not None and np.any(np.asarray(true_reference) >= 0):
        out["reference_accuracy"] = reference_accuracy(true_reference, estimate.reference)
    if true_concepts:
        par = par_location_words(estimate, true_concepts, distance_mean, distance_sd,
                                 n_test, seed)
        out["par"], out["par_by_word"] = par["par"], par["par_by_word"]
        oracle = oracle_estimate(true_concepts, distance_mean, distance_sd)
        out["par_oracle"] = par_location_words(oracle, true_concepts, distance_mean, distance_sd,
                                               n_test, seed)["par"]
    if estimate.object_table is not None:
        out["learned_object_words"] = list(estimate.object_words)
        if true_object_words:
            out.update(object_word_metrics(estimate, true_object_words))
    return out
