"""Simulated phoneme recognizer: the built-in acoustic front end (paper Sec. 3.3.1, 5.1).

The paper recognises its 76 utterances with Julius 4.5 and the dictation-kit acoustic model.  No
Japanese recognizer runs offline here, so :class:`SimulatedRecognizer` turns the *true* phonemes
of an utterance into a phoneme lattice with realistic errors:

1. **Error draw.**  Each true phoneme is substituted with probability ``per * sub_share``
   (the substitute drawn from the confusion matrix of ``data/japanese_confusion.toml``), deleted
   with probability ``per * deletion_share``, and followed by an inserted phoneme with
   probability ``per * insertion_share`` (drawn from the file's insertion distribution).  So the
   expected number of errors per true phoneme, E[(S + D + I) / N], is exactly ``per``.
2. **Lattice.**  A sausage (confusion network): one slot per hypothesis phoneme, plus an
   epsilon-best slot where a phoneme was deleted.  The erroneous hypothesis is each slot's best
   arc; ``Poisson(density - 1)`` competitors are added per slot, so ``density`` is the expected
   number of arcs per slot.  A competitor is the *true* phoneme (or epsilon, for an inserted
   phoneme) with probability ``correct_in_competitors``; the others come from the confusion row.
   Competitors score at least ``min_margin`` below the best arc, so the lattice's 1-best path is
   the erroneous hypothesis.

Everything is drawn from a :class:`numpy.random.Generator`; the same seed gives the same lattice,
and :meth:`SimulatedRecognizer.recognize_corpus` gives each utterance an independent stream
(``SeedSequence.spawn``), so adding an utterance does not change the others.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rapidfuzz.distance import Levenshtein

from .lattice import EPS, Lattice
from .phonemes import JULIUS_PHONEMES, romaji_to_phonemes

__all__ = ["Confusion", "load_confusion", "SimulatedRecognizer", "SimulatedUtterance",
           "DEFAULT_CONFUSION", "corpus_phonemes", "phoneme_error_rate", "one_best"]

#: The confusion data shipped with the package.
DEFAULT_CONFUSION = Path(__file__).parent / "data" / "japanese_confusion.toml"
_SUM_TOL = 1e-6


# ---------------------------------------------------------------------- confusion data
@dataclass(frozen=True)
class Confusion:
    """Substitution and insertion distributions over ``phonemes``.

    ``substitution[i, j]`` = p(recognised as phonemes[j] | phonemes[i] substituted), zero
    diagonal; ``insertion[j]`` = p(an inserted phoneme is phonemes[j]).
    """

    phonemes: tuple[str, ...]
    substitution: np.ndarray
    insertion: np.ndarray
    source: str = "confusion"

    @property
    def index(self) -> dict[str, int]:
        return {p: i for i, p in enumerate(self.phonemes)}

    @classmethod
    def from_dict(cls, data: dict, source: str = "confusion",
                  inventory: tuple[str, ...] = JULIUS_PHONEMES) -> "Confusion":
        """Validate a parsed confusion file; every error names ``source`` and the field."""
        index = {p: i for i, p in enumerate(inventory)}
        for table in ("substitution", "insertion"):
            if not isinstance(data.get(table), dict):
                raise ValueError(f"{source}: missing table [{table}]")
        extra = set(data) - {"format", "substitution", "insertion"}
        if extra:
            raise ValueError(f"{source}: unknown key {sorted(extra)[0]!r}")
        sub = np.zeros((len(inventory), len(inventory)))
        for row, dist in data["substitution"].items():
            if row not in index:
                raise ValueError(f"{source}: substitution.{row}: unknown phoneme {row!r}")
            if row in (dist if isinstance(dist, dict) else {}):
                raise ValueError(f"{source}: substitution.{row}.{row}: a phoneme cannot be "
                                 "substituted by itself (the row is p(recognised as | substituted))")
            sub[index[row]] = _distribution(dist, index, f"substitution.{row}", source)
        missing = [p for p in inventory if p not in data["substitution"]]
        if missing:
            raise ValueError(f"{source}: substitution: no row for phoneme {missing[0]!r}; "
                             "every phoneme of the inventory needs one")
        ins = _distribution(data["insertion"], index, "insertion", source)
        return cls(phonemes=tuple(inventory), substitution=sub, insertion=ins, source=source)


def _distribution(dist, index: dict[str, int], field: str, source: str) -> np.ndarray:
    """A {phoneme: probability} table as a vector; must be non-negative and sum to 1."""
    if not isinstance(dist, dict) or not dist:
        raise ValueError(f"{source}: {field}: must be a non-empty table of phoneme = probability")
    out = np.zeros(len(index))
    for p, v in dist.items():
        if p not in index:
            raise ValueError(f"{source}: {field}.{p}: unknown phoneme {p!r}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
            raise ValueError(f"{source}: {field}.{p}: must be a finite probability >= 0, got {v!r}")
        out[index[p]] = float(v)
    total = float(out.sum())
    if abs(total - 1.0) > _SUM_TOL:
        raise ValueError(f"{source}: {field}: probabilities sum to {total:.6g}, not 1")
    return out / total


def load_confusion(path: str | Path | None = None) -> Confusion:
    """Read and validate a confusion file (default: the shipped Japanese data)."""
    path = Path(DEFAULT_CONFUSION if path is None else path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: confusion file not found") from None
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: invalid TOML: {err}") from None
    return Confusion.from_dict(data, source=str(path))


# ---------------------------------------------------------------------- the recognizer
@dataclass(frozen=True)
class SimulatedUtterance:
    """One simulated recognition: the lattice plus the error draw behind it."""

    name: str
    truth: tuple[str, ...]
    hypothesis: tuple[str, ...]     # the lattice's 1-best path (epsilons dropped)
    n_sub: int
    n_del: int
    n_ins: int
    lattice: Lattice

    @property
    def n_errors(self) -> int:
        return self.n_sub + self.n_del + self.n_ins


@dataclass(frozen=True)
class _Slot:
    best: str            # label of the 1-best arc (EPS in a deletion slot)
    true: str | None     # the true phoneme here (EPS for an inserted phoneme)


class SimulatedRecognizer:
    """Phoneme lattices with a configured phoneme error rate (see the module docstring).

    ``per``: expected (S + D + I) / N of the 1-best path, in [0, 1).  ``density``: expected arcs
    per lattice slot, >= 1 (1 gives a single path).  ``insertion_share`` / ``deletion_share``:
    fractions of the errors that are insertions / deletions (the rest are substitutions).
    ``best_cost_mean``: mean of -ac of a 1-best arc (nats, Gamma with shape 4).
    ``margin_mean`` / ``correct_margin_mean``: mean extra cost of a competitor below the best arc
    (exponential), for a confusion competitor / the true phoneme; ``min_margin`` is added to both,
    so the best arc wins every slot strictly.
    """

    def __init__(self, per: float = 0.20, density: float = 1.5, confusion: Confusion | str | Path | None = None,
                 *, insertion_share: float = 0.2, deletion_share: float = 0.2,
                 correct_in_competitors: float = 0.7, best_cost_mean: float = 0.5,
                 margin_mean: float = 2.0, correct_margin_mean: float = 1.0, min_margin: float = 0.1):
        _check(0.0 <= per < 1.0, "per", per, "in [0, 1)")
        _check(density >= 1.0 and np.isfinite(density), "density", density, ">= 1 (expected arcs per slot)")
        _check(0.0 <= insertion_share <= 1.0, "insertion_share", insertion_share, "in [0, 1]")
        _check(0.0 <= deletion_share <= 1.0, "deletion_share", deletion_share, "in [0, 1]")
        _check(insertion_share + deletion_share <= 1.0, "insertion_share + deletion_share",
               insertion_share + deletion_share, "<= 1")
        _check(0.0 <= correct_in_competitors <= 1.0, "correct_in_competitors", correct_in_competitors, "in [0, 1]")
        for fld, v in (("best_cost_mean", best_cost_mean), ("margin_mean", margin_mean),
                       ("correct_margin_mean", correct_margin_mean), ("min_margin", min_margin)):
            _check(v > 0 and np.isfinite(v), fld, v, "> 0")
        self.per, self.density = float(per), float(density)
        self.insertion_share, self.deletion_share = float(insertion_share), float(deletion_share)
        self.correct_in_competitors = float(correct_in_competitors)
        self.best_cost_mean, self.margin_mean = float(best_cost_mean), float(margin_mean)
        self.correct_margin_mean, self.min_margin = float(correct_margin_mean), float(min_margin)
        self.confusion = confusion if isinstance(confusion, Confusion) else load_confusion(confusion)
        self._index = self.confusion.index

    @classmethod
    def from_config(cls, settings, confusion=None) -> "SimulatedRecognizer":
        """Build from a ``RescamConfig.recognizer`` section."""
        fields = settings.model_dump()
        fields.pop("seed_offset", None)
        return cls(confusion=confusion, **fields)

    # -- error rates per true phoneme (their sum is ``per``)
    @property
    def p_sub(self) -> float:
        return self.per * (1.0 - self.insertion_share - self.deletion_share)

    @property
    def p_del(self) -> float:
        return self.per * self.deletion_share

    @property
    def p_ins(self) -> float:
        return self.per * self.insertion_share

    # ------------------------------------------------------------------ public API
    def lattice(self, phonemes, *, rng: np.random.Generator | None = None, seed=None,
                name: str = "utterance") -> Lattice:
        """The phoneme lattice of one utterance (see :meth:`simulate`)."""
        return self.simulate(phonemes, rng=rng, seed=seed, name=name).lattice

    def simulate(self, phonemes, *, rng: np.random.Generator | None = None, seed=None,
                 name: str = "utterance") -> SimulatedUtterance:
        """Draw errors for the true ``phonemes`` and build the lattice around the hypothesis."""
        truth = self._check_phonemes(phonemes, name)
        rng = _generator(rng, seed)
        slots, counts = self._draw_errors(truth, rng)
        while not any(s.best != EPS for s in slots):   # everything deleted: nothing to recognise
            slots, counts = self._draw_errors(truth, rng)
        lat = self._build(slots, rng, name)
        hyp = tuple(s.best for s in slots if s.best != EPS)
        return SimulatedUtterance(name=name, truth=truth, hypothesis=hyp, n_sub=counts[0],
                                  n_del=counts[1], n_ins=counts[2], lattice=lat)

    def simulate_corpus(self, utterances, names=None, seed=0) -> list[SimulatedUtterance]:
        """:meth:`simulate` per utterance, each on its own stream spawned from ``seed``."""
        utterances = list(utterances)
        names = [f"utt{i:03d}" for i in range(len(utterances))] if names is None else list(names)
        if len(names) != len(utterances):
            raise ValueError(f"names: {len(names)} names for {len(utterances)} utterances")
        streams = np.random.SeedSequence(seed).spawn(len(utterances))
        return [self.simulate(u, rng=np.random.default_rng(s), name=n)
                for u, n, s in zip(utterances, names, streams)]

    def recognize_corpus(self, utterances, names=None, seed=0) -> list[Lattice]:
        """The phoneme lattices of a corpus (independent per-utterance streams from ``seed``)."""
        return [u.lattice for u in self.simulate_corpus(utterances, names, seed)]

    # ------------------------------------------------------------------ internals
    def _check_phonemes(self, phonemes, name: str) -> tuple[str, ...]:
        truth = tuple(phonemes)
        if not truth:
            raise ValueError(f"{name}: empty utterance; there are no phonemes to recognise")
        for p in truth:
            if p not in self._index:
                raise ValueError(f"{name}: unknown phoneme {p!r} (not in the Julius inventory)")
        return truth

    def _draw_errors(self, truth, rng) -> tuple[list[_Slot], tuple[int, int, int]]:
        """The slots of the sausage and the (S, D, I) counts."""
        conf, idx = self.confusion, self._index
        u = rng.random(len(truth))
        ins = rng.random(len(truth)) < self.p_ins
        slots: list[_Slot] = []
        n_sub = n_del = n_ins = 0
        for i, p in enumerate(truth):
            if u[i] < self.p_sub:
                sub = conf.phonemes[rng.choice(len(conf.phonemes), p=conf.substitution[idx[p]])]
                slots.append(_Slot(best=sub, true=p)); n_sub += 1
            elif u[i] < self.p_sub + self.p_del:
                slots.append(_Slot(best=EPS, true=p)); n_del += 1
            else:
                slots.append(_Slot(best=p, true=p))
            if ins[i]:
                extra = conf.phonemes[rng.choice(len(conf.phonemes), p=conf.insertion)]
                slots.append(_Slot(best=extra, true=EPS)); n_ins += 1
        return slots, (n_sub, n_del, n_ins)

    def _competitors(self, slot: _Slot, k: int, rng) -> list[tuple[str, bool]]:
        """Up to ``k`` distinct competitor labels, each flagged when it is the true label."""
        if k == 0:
            return []
        out: list[tuple[str, bool]] = []
        if slot.true != slot.best and rng.random() < self.correct_in_competitors:
            out.append((slot.true, True))
        # the others are confusions of the phoneme heard (the true one where nothing was heard)
        row_of = slot.best if slot.best != EPS else slot.true
        row = self.confusion.substitution[self._index[row_of]].copy()
        for lab in [slot.best] + [lab for lab, _ in out]:
            if lab in self._index:
                row[self._index[lab]] = 0.0
        n_more = min(k - len(out), int(np.count_nonzero(row)))
        if n_more > 0:
            picks = rng.choice(row.size, size=n_more, replace=False, p=row / row.sum())
            out.extend((self.confusion.phonemes[j], False) for j in picks)
        return out

    def _build(self, slots: list[_Slot], rng, name: str) -> Lattice:
        """Sausage lattice: node i -> i+1 per kept slot, best arc first."""
        src, dst, labels, ac = [], [], [], []
        node = 0
        for slot in slots:
            k = int(rng.poisson(self.density - 1.0))
            if slot.best == EPS and k == 0:
                continue           # a lone epsilon arc adds nothing: the deletion is silent
            best = -rng.gamma(4.0, self.best_cost_mean / 4.0)
            arcs = [(slot.best, best)]
            for lab, is_true in self._competitors(slot, k, rng):
                scale = self.correct_margin_mean if is_true else self.margin_mean
                arcs.append((lab, best - self.min_margin - rng.exponential(scale)))
            for lab, score in arcs:
                src.append(node); dst.append(node + 1); labels.append(lab); ac.append(score)
            node += 1
        return Lattice(n_nodes=node + 1, src=src, dst=dst, labels=labels, ac=ac, name=name)


def _check(ok: bool, field: str, value, what: str) -> None:
    if not ok:
        raise ValueError(f"{field} must be {what}, got {value!r}")


def _generator(rng, seed) -> np.random.Generator:
    if rng is not None and seed is not None:
        raise ValueError("give either rng or seed, not both")
    return rng if rng is not None else np.random.default_rng(seed)


# ---------------------------------------------------------------------- corpus helpers
def corpus_phonemes(scene_set) -> tuple[list[str], list[tuple[str, ...]]]:
    """(scene ids, true phonemes) of a :class:`~rescam.scenes.schema.SceneSet`'s transcripts.

    Words are tokenised one by one (so no phoneme spans a word boundary) and concatenated:
    the recognizer hears unsegmented speech.
    """
    names, utts = [], []
    for sc in scene_set.scenes:
        words = sc.utterance.transcript.split()
        names.append(sc.id)
        utts.append(tuple(p for w in words for p in romaji_to_phonemes(w)))
    return names, utts


def one_best(lattice: Lattice) -> tuple[str, ...]:
    """The labels of the lattice's best path (epsilons dropped)."""
    return lattice.nbest(1)[0][0]


def phoneme_error_rate(hypotheses, references) -> float:
    """Corpus PER: sum of token Levenshtein distances / sum of reference lengths."""
    hypotheses, references = list(hypotheses), list(references)
    if len(hypotheses) != len(references):
        raise ValueError(f"{len(hypotheses)} hypotheses for {len(references)} references")
    n = sum(len(r) for r in references)
    if n == 0:
        raise ValueError("references are empty; PER is undefined")
    return sum(Levenshtein.distance(list(h), list(r)) for h, r in zip(hypotheses, references)) / n
