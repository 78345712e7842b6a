"""Quality of unsupervised word segmentation: boundary / token F and best PAR against a lexicon.

Words are given as romaji strings (tokenised by
:func:`~rescam.lexicon.phonemes.romaji_to_phonemes`) or as sequences of phoneme tokens.

**Alignment rule (error-ful hypotheses).**  The hypothesis phonemes ``H`` (its words
concatenated) are aligned to the true phonemes ``R`` with rapidfuzz's Levenshtein opcodes
(``opcodes(H, R)``).  Every hypothesis position ``i`` (the gap before ``H[i]``; ``0`` and
``len(H)`` are the utterance edges) maps to an *interval* ``[lo, hi]`` of reference positions:

* ``equal`` / ``replace`` blocks map position ``i1 + k`` to ``j1 + k``;
* hypothesis phonemes missing from the reference (``delete`` blocks) all map to ``j1``: a
  boundary inside inserted material lands before the next true phoneme;
* reference phonemes missing from the hypothesis (``insert`` blocks, ``i1 == i2``) widen the
  interval of position ``i1`` to ``[j1, j2]``: a boundary next to a deletion may stand for any
  true boundary in the gap (the deleted phonemes give no evidence where it was).

A hypothesis *boundary* (a gap between two of its words) is correct if an unused true boundary
lies in its interval (one-to-one, left to right).  A hypothesis *token* (word) spanning
``H[i:i']`` is correct if an unused true word ``R[j:j']`` has ``j`` in the interval of ``i``
and ``j'`` in that of ``i'``: token F judges where the word boundaries fall, not whether the
phonemes were recognised correctly (PAR does that).  On error-free input every interval is a
single position and both reduce to the usual definitions.  Precision, recall and F are
micro-averaged over the corpus (counts summed first); utterance edges are not boundaries.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from rapidfuzz.distance import Levenshtein

from rescam.lexicon.phonemes import romaji_to_phonemes

__all__ = ["SegmentationScores", "align_positions", "segmentation_counts", "segmentation_scores",
           "best_par", "par_coverage", "as_phonemes"]


def as_phonemes(word) -> tuple[str, ...]:
    """A word as phoneme tokens: a romaji ``str`` is tokenised, a sequence is taken as tokens."""
    if isinstance(word, str):
        return romaji_to_phonemes(word)
    return tuple(word)


def align_positions(hyp: Sequence[str], ref: Sequence[str]) -> list[tuple[int, int]]:
    """Interval ``(lo, hi)`` of reference positions for every hypothesis position ``0..len(hyp)``."""
    hyp, ref = list(hyp), list(ref)
    lo = [len(ref) + 1] * (len(hyp) + 1)
    hi = [-1] * (len(hyp) + 1)

    def touch(i, a, b):
        lo[i] = min(lo[i], a)
        hi[i] = max(hi[i], b)

    for op in Levenshtein.opcodes(hyp, ref):
        tag, i1, i2, j1, j2 = op.tag, op.src_start, op.src_end, op.dest_start, op.dest_end
        if tag in ("equal", "replace"):
            for k in range(i2 - i1):
                touch(i1 + k, j1 + k, j1 + k)
        elif tag == "delete":                     # hypothesis phonemes absent from the reference
            for i in range(i1, i2):
                touch(i, j1, j1)
        elif tag == "insert":                     # reference phonemes absent from the hypothesis
            touch(i1, j1, j2)
    touch(len(hyp), len(ref), len(ref))
    return list(zip(lo, hi))


def _edges(words) -> list[int]:
    out, pos = [0], 0
    for w in words:
        pos += len(w)
        out.append(pos)
    return out


def segmentation_counts(hyp_words, ref_words) -> dict[str, int]:
    """Counts of one utterance: boundaries and tokens (hypothesis, reference, correct)."""
    hyp_words = [as_phonemes(w) for w in hyp_words]
    ref_words = [as_phonemes(w) for w in ref_words]
    hyp = [p for w in hyp_words for p in w]
    ref = [p for w in ref_words for p in w]
    if not ref:
        raise ValueError("reference utterance is empty; segmentation scores are undefined")
    iv = align_positions(hyp, ref)
    h_edges, r_edges = _edges(hyp_words), _edges(ref_words)
    # boundaries: internal edges only
    true_b = sorted(set(r_edges[1:-1]))
    used = set()
    b_ok = 0
    for i in h_edges[1:-1]:
        lo, hi = iv[i]
        for j in true_b:
            if lo <= j <= hi and j not in used:
                used.add(j)
                b_ok += 1
                break
    # tokens
    true_tok = list(zip(r_edges[:-1], r_edges[1:]))
    used_t = set()
    t_ok = 0
    for a, b in zip(h_edges[:-1], h_edges[1:]):
        (la, ha), (lb, hb) = iv[a], iv[b]
        for k, (ja, jb) in enumerate(true_tok):
            if k not in used_t and la <= ja <= ha and lb <= jb <= hb:
                used_t.add(k)
                t_ok += 1
                break
    return {"hyp_boundaries": len(h_edges) - 2 if hyp_words else 0, "ref_boundaries": len(true_b),
            "correct_boundaries": b_ok, "hyp_tokens": len(hyp_words), "ref_tokens": len(ref_words),
            "correct_tokens": t_ok}


def _prf(correct: int, n_hyp: int, n_ref: int) -> tuple[float, float, float]:
    p = correct / n_hyp if n_hyp else (1.0 if n_ref == 0 else 0.0)
    r = correct / n_ref if n_ref else 1.0
    f = 2 * p * r / (p + r) if p + r > 0 else 0.0
    return p, r, f


@dataclass(frozen=True)
class SegmentationScores:
    boundary_precision: float
    boundary_recall: float
    boundary_f: float
    token_precision: float
    token_recall: float
    token_f: float
    counts: dict


def segmentation_scores(hyp_corpus, ref_corpus) -> SegmentationScores:
    """Micro-averaged boundary and token precision / recall / F over utterances."""
    hyp_corpus, ref_corpus = list(hyp_corpus), list(ref_corpus)
    if len(hyp_corpus) != len(ref_corpus):
        raise ValueError(f"{len(hyp_corpus)} hypothesis utterances for {len(ref_corpus)} references")
    tot: dict[str, int] = {}
    for h, r in zip(hyp_corpus, ref_corpus):
        for k, v in segmentation_counts(h, r).items():
            tot[k] = tot.get(k, 0) + v
    bp, br, bf = _prf(tot["correct_boundaries"], tot["hyp_boundaries"], tot["ref_boundaries"])
    tp, tr, tf = _prf(tot["correct_tokens"], tot["hyp_tokens"], tot["ref_tokens"])
    return SegmentationScores(bp, br, bf, tp, tr, tf, tot)


def best_par(word, lexicon: Iterable) -> tuple[float, object]:
    """(best PAR, entry): the lexicon entry closest to ``word`` (the correct word).

    PAR is :func:`~rescam.lexicon.phonemes.phoneme_accuracy`'s
    ``max(0, 1 - Levenshtein(entry, word) / len(word))`` over phoneme tokens.  Ties keep the
    first entry in sorted order; an empty lexicon gives ``(0.0, None)``.
    """
    ref = as_phonemes(word)
    if not ref:
        raise ValueError("correct word is empty; PAR is undefined")
    best, arg = 0.0, None
    entries = sorted(lexicon, key=lambda e: e if isinstance(e, str) else " ".join(e))
    for e in entries:
        par = max(0.0, 1.0 - Levenshtein.distance(list(as_phonemes(e)), list(ref)) / len(ref))
        if arg is None or par > best:
            best, arg = par, e
    return best, arg


def par_coverage(words: Iterable, lexicons: Sequence[Iterable], threshold: float = 0.8) -> dict:
    """Per correct word: best PAR in each lexicon and in how many lexicons it is >= threshold."""
    out = {}
    for w in words:
        per = [best_par(w, lex) for lex in lexicons]
        out[w] = {"best_par": [p for p, _ in per], "best_entry": [e for _, e in per],
                  "n_lists": sum(p >= threshold for p, _ in per), "max_par": max(p for p, _ in per)}
    return out
