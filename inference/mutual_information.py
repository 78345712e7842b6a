"""Mutual information I^R between concepts and location words, eq. (16) (paper section 3.3.3).

    I^R = sum_n sum_s phi_{s,n} N_s log( phi_{s,n} / sum_s' phi_{s',n} N_s' )          (16)

with ``phi_{s,n} = phi_s[w_{n, z_n}]`` the probability concept s gives scene n's location word and
``N_s`` the share of scenes assigned to concept s.  Algorithm 1 step (iii) keeps the word list
with the largest I^R.

We evaluate eq. (16) on every posterior draw and average over draws: the sums over s make it
invariant to label switching, so no label alignment is needed, and the average is the posterior
mean of the criterion rather than its value at one point estimate.

Two other readings of "the mutual information between concepts and location words", offered as
``iterative.selection`` (not the paper's; docs/algorithm1.md, "Which list eq. (16) selects"):

- ``types``: the mutual information of p(w, s) proportional to N_s phi_s(w) over word *types*
  (the list's real words), the first line of eq. (16) summed over (w, s) pairs instead of scenes;
- ``plugin``: the mutual information of the scenes' (C_n, w_{n z_n}) pairs, counted per draw;
  with ReSCAM+O the same count over (C^O_n, w_{n z^O_n}) is added (I^O + I^R of Sec. 4.3, read
  the same way).

Eq. (16) as written weighs each scene by phi_s of its word, so it rewards lists whose location
words are concentrated on few types; under recognition noise a fragment shared by a word's
variants ('dari' of 'hidari', 'hidadi') is more concentrated than any whole variant. Both other
readings are unchanged when a concept's tokens spread over variants that no other concept uses.
"""

from __future__ import annotations

import numpy as np

__all__ = ["mutual_information", "mutual_information_draws", "object_mutual_information", "location_word_ids",
           "type_mutual_information", "plugin_mutual_information", "object_plugin_mutual_information",
           "SELECTIONS"]

#: The values of ``iterative.selection``: eq. (16) as written, and the two readings above.
SELECTIONS = ("eq16", "types", "plugin")


def location_word_ids(words: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``w[n, z_n]`` for draws: ``words`` [N, T] and ``z`` [..., N] -> [..., N]."""
    n = np.arange(words.shape[0])
    return words[n, z]


def mutual_information_draws(C: np.ndarray, z: np.ndarray, phi: np.ndarray, words: np.ndarray,
                             num_concepts: int | None = None, mask: np.ndarray | None = None) -> np.ndarray:
    """Eq. (16) for each draw: ``C``, ``z`` [D, N], ``phi`` [D, S, V], ``words`` [N, T] -> [D].

    Concepts with no scene have N_s = 0 and drop out of both sums, as in the paper. ``mask``
    [D, N] (optional) leaves scenes out of both N_s and the sum over n: I^O of section 4.3 (the
    same formula over C^O, z^O, phi^O) skips the scenes without an object word.
    """
    C, z, phi = np.asarray(C), np.asarray(z), np.asarray(phi, np.float64)
    D, N = C.shape
    S = phi.shape[1] if num_concepts is None else num_concepts
    keep = np.ones((D, N)) if mask is None else np.asarray(mask, np.float64)
    share = np.zeros((D, S))
    np.add.at(share, (np.repeat(np.arange(D), N), C.ravel()), (keep / N).ravel())   # N_s [D, S]
    w = location_word_ids(np.asarray(words), z)                              # [D, N]
    p = np.take_along_axis(phi, w[:, None, :], axis=2)                        # phi_{s,n} [D, S, N]
    joint = p * share[:, :, None] * keep[:, None, :]
    marginal = joint.sum(axis=1, keepdims=True)                              # sum_s' phi_{s'n} N_s'
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(joint > 0, joint * np.log(p / marginal), 0.0)
    return terms.sum(axis=(1, 2))


def mutual_information(C, z, phi, words) -> float:
    """Posterior mean of eq. (16) over the draws of one word list (see module docstring)."""
    return float(np.mean(mutual_information_draws(C, z, phi, words)))


def object_mutual_information(C_O, z_O, z, phi_O, words) -> float:
    """I^O of section 4.3: eq. (16) between the object categories C^O and the object words
    w_{n z^O_n}, posterior mean over the draws; scenes without an object word (z^O = z^R, a
    one-word utterance) are left out."""
    return float(np.mean(mutual_information_draws(C_O, z_O, phi_O, words, mask=np.asarray(z_O) != np.asarray(z))))


def _mi_of_joint(joint: np.ndarray) -> np.ndarray:
    """Mutual information of each normalised joint table ``joint`` [D, A, B] -> [D]."""
    pa, pb = joint.sum(axis=2, keepdims=True), joint.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(joint > 0, joint * np.log(joint / (pa * pb)), 0.0)
    return terms.sum(axis=(1, 2))


def type_mutual_information(C, phi, real) -> float:
    """``types`` (module docstring): ``C`` [D, N], ``phi`` [D, S, V], ``real`` [V] bool (the
    list's words, not its padding) -> posterior mean."""
    C, phi = np.asarray(C), np.asarray(phi, np.float64)[:, :, np.asarray(real, bool)]
    D, N = C.shape
    share = np.zeros((D, phi.shape[1]))
    np.add.at(share, (np.repeat(np.arange(D), N), C.ravel()), 1.0 / N)          # N_s [D, S]
    joint = share[:, :, None] * phi
    joint /= joint.sum(axis=(1, 2), keepdims=True)
    return float(np.mean(_mi_of_joint(joint)))


def plugin_mutual_information(C, z, words, vocab_size: int, mask=None) -> float:
    """``plugin`` (module docstring): the scenes' (C_n, w_{n z_n}) counts per draw -> posterior
    mean. ``C``, ``z`` [D, N], ``words`` [N, T] ids below ``vocab_size``. ``mask`` [D, N]
    (optional) leaves scenes out of a draw's table: the object half of ReSCAM+O's score skips the
    scenes without an object word, as :func:`object_mutual_information` does."""
    C, w = np.asarray(C), location_word_ids(np.asarray(words), np.asarray(z))
    D, N = C.shape
    keep = np.ones((D, N)) if mask is None else np.asarray(mask, np.float64)
    weight = keep / np.maximum(keep.sum(axis=1, keepdims=True), 1.0)      # each draw's table sums to 1
    counts = np.zeros((D, int(C.max()) + 1, vocab_size))
    np.add.at(counts, (np.repeat(np.arange(D), N), C.ravel(), w.ravel()), weight.ravel())
    return float(np.mean(_mi_of_joint(counts)))


def object_plugin_mutual_information(C_O, z_O, z, words, vocab_size: int) -> float:
    """``plugin`` for the object half of ReSCAM+O's score (Sec. 4.3): the plug-in MI of the
    scenes' (C^O_n, w_{n z^O_n}) pairs, scenes without an object word (z^O = z^R) left out."""
    return plugin_mutual_information(C_O, z_O, words, vocab_size, mask=np.asarray(z_O) != np.asarray(z))
