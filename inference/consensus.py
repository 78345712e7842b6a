"""Step (iii) by consensus: select the word list that agrees most with the other lists on each
scene's location word (``iterative.selection = "consensus"``; not in the paper).

The K lists of Algorithm 1 are K independent chains of the segmenter (``lexicon/segmenter.py``),
so they are K draws of the segmentation given the current language model.  Eq. (16) picks one of
them by how concentrated its location words are on few types, and a fragment shared by a word's
recognition variants ('hida' of 'hidari', 'hidadi') is more concentrated than the whole word
(docs/algorithm1.md, "Which list eq. (16) selects").  The consensus reading instead takes the
draw closest to all the others: the minimum-Bayes-risk choice among the K draws under the loss
"fraction of scenes whose location word differs", with the draws weighted equally,

    A_k = 1/K sum_j 1/N sum_n [ w^k_n == w^j_n ],      k* = argmax_k A_k,

where ``w^k_n`` is the location word of scene n in list k (the posterior mode of w_{n z_n} over
that list's concept-learning draws, compared as spellings since each list has its own
vocabulary).  With ReSCAM+O the object words count too: the agreement is the mean of the two
per-scene rates.  The sum runs over all K lists, list k included (its own term is 1), so two
lists with the same words on every scene get the same A_k; such ties are broken by the list's
eq. (16) score (I^O + I^R with ReSCAM+O), so among lists with the same words the paper's
criterion decides.  (Leaving list k's own term out gives (K A_k - 1) / (K - 1), the same order.)

``iterative.consensus_weight = lam > 0`` weighs the lists by their eq. (16) scores I_j,

    A_k = sum_j p_j 1/N sum_n [ w^k_n == w^j_n ],      p_j = exp(lam I_j) / sum_i exp(lam I_i),

the expected agreement under p; lam = 0 is the equal-weight rule above, and a large lam
approaches eq. (16)'s own choice.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["agreement_matrix", "consensus_scores", "select_by_consensus"]


def agreement_matrix(words: Sequence[Sequence[str]]) -> np.ndarray:
    """``words`` [K][N] (per list, per scene) -> [K, K]: the fraction of scenes on which two lists
    give the same spelling (1 on the diagonal)."""
    lists = list(words)
    if not lists:
        raise ValueError("consensus: no word lists to compare")
    n = {len(w) for w in lists}
    if len(n) != 1:
        raise ValueError(f"consensus: the lists have different numbers of scenes {sorted(n)}")
    # one integer code per spelling across all lists, so the comparison is one array op
    codes = {}
    table = np.array([[codes.setdefault(str(s), len(codes)) for s in w] for w in lists], dtype=np.int64)
    if table.shape[1] == 0:
        return np.ones((len(lists), len(lists)))
    return (table[:, None, :] == table[None, :, :]).mean(axis=2)


def consensus_scores(*word_sets: Sequence[Sequence[str]], scores: Sequence[float] | None = None,
                     weight: float = 0.0) -> np.ndarray:
    """A_k of the module docstring for each list: the expected agreement with the K lists (itself
    included), averaged over the word sets given (location words; with ReSCAM+O also object
    words), the lists weighed equally or, with ``weight`` > 0, in proportion to exp(weight x
    ``scores``)."""
    if not word_sets:
        raise ValueError("consensus: no word sets given")
    A = np.mean([agreement_matrix(w) for w in word_sets], axis=0)
    K = A.shape[0]
    if weight < 0 or not np.isfinite(weight):
        raise ValueError(f"consensus: the weight must be finite and >= 0, got {weight}")
    logp = np.zeros(K)
    if weight > 0:
        if scores is None or len(scores) != K:
            raise ValueError(f"consensus: a weight needs one score per list ({K})")
        logp = weight * np.asarray(scores, float)
    p = np.exp(logp - logp.max())
    return A @ (p / p.sum())


def select_by_consensus(agreement: np.ndarray, scores: Sequence[float], tol: float = 1e-12) -> int:
    """The list with the largest agreement; among lists tied within ``tol``, the one with the
    largest ``scores`` (eq. 16).  With equal weights the agreements are multiples of 1 / (K N),
    so ``tol`` only absorbs float rounding between lists whose sums run in another order; with
    weights two lists closer than ``tol`` also count as tied."""
    agreement, scores = np.asarray(agreement, float), np.asarray(scores, float)
    if agreement.shape != scores.shape:
        raise ValueError(f"consensus: {agreement.shape[0]} agreements for {scores.shape[0]} scores")
    tied = np.flatnonzero(agreement >= agreement.max() - tol)
    return int(tied[np.argmax(scores[tied])])
