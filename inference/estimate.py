"""Point estimates from posterior samples with label switching handled (paper Sec. 3.3.2, App. A).

The paper reports "a mean of samples obtained after burn-in" (Sec. 3.3.2).  Concept labels are
exchangeable under the CRP (eq. 8), so raw per-label means are meaningless; we first fix a
partition by Dahl's (2006) least-squares clustering and then align every draw's labels to it
before averaging (see :func:`point_estimate`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import i0e

_REQUIRED = ("C", "pi", "mu", "lam", "nu", "kappa", "phi", "psi")


@dataclass(frozen=True)
class PointEstimate:
    """Posterior point estimate (docs/contracts.md).

    ``partition`` [N] Dahl partition (0..S_hat-1 by decreasing size), ``reference`` [N] mode of
    pi_n, ``weights`` [S_hat] = N_s of eq. (16), ``mu``/``lam`` scalars (eqs. 3-4), ``nu`` [S_hat]
    circular means (rad, eq. 5), ``kappa`` [S_hat] (eq. 6), ``phi`` [S_hat, V] (eq. 11), ``psi``
    [V] (eq. 12), ``vocab`` the word strings.
    """

    partition: np.ndarray
    reference: np.ndarray
    weights: np.ndarray
    mu: float
    lam: float
    nu: np.ndarray
    kappa: np.ndarray
    phi: np.ndarray
    psi: np.ndarray
    vocab: tuple[str, ...]
    object_table: np.ndarray | None = None      # ReSCAM+O: [K, V] p(w | O = o) of eq. (25)
    object_category: np.ndarray | None = None   # ReSCAM+O: [N] posterior mode of C^O_n

    @property
    def object_words(self) -> tuple[str, ...] | None:
        """ReSCAM+O: per recognised category o, the object word argmax_w p(w | O = o) (eq. 25)."""
        if self.object_table is None:
            return None
        return tuple(self.vocab[int(i)] for i in np.argmax(self.object_table, axis=1))

    @property
    def n_concepts(self) -> int:
        """S_hat, the number of concepts of the point estimate."""
        return int(self.weights.shape[0])

    @property
    def location_words(self) -> tuple[str, ...]:
        """Per concept, the word ``argmax_w phi_s[w]`` (the learned location word)."""
        return tuple(self.vocab[int(i)] for i in np.argmax(self.phi, axis=1))


# ---------------------------------------------------------------------------------------------
# Dahl least-squares clustering
# ---------------------------------------------------------------------------------------------

def _dense_labels(C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per draw, relabel C[d] to 0..K_d-1; return (labels [D, N], K [D])."""
    D, N = C.shape
    order = np.argsort(C, axis=1, kind="stable")
    sorted_c = np.take_along_axis(C, order, axis=1)
    new = np.zeros((D, N), dtype=bool)
    new[:, 1:] = sorted_c[:, 1:] != sorted_c[:, :-1]
    ranks = np.cumsum(new, axis=1)
    dense = np.empty_like(ranks)
    np.put_along_axis(dense, order, ranks, axis=1)
    return dense, ranks[:, -1] + 1


def _one_hot_block(dense: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Stack the one-hot matrices of several draws side by side: [N, sum K_d] float32."""
    D, N = dense.shape
    offsets = np.concatenate([[0], np.cumsum(K)[:-1]])
    cols = dense + offsets[:, None]
    O = np.zeros((N, int(K.sum())), dtype=np.float32)
    O[np.tile(np.arange(N), D), cols.ravel()] = 1.0
    return O


def _draw_chunks(K: np.ndarray, max_cols: int):
    """Split draw indices into consecutive chunks with at most ``max_cols`` one-hot columns."""
    start, cols = 0, 0
    for d, k in enumerate(K):
        if cols and cols + k > max_cols:
            yield slice(start, d)
            start, cols = d, 0
        cols += int(k)
    yield slice(start, len(K))


def similarity_matrix(C: np.ndarray, max_cols: int = 4096) -> np.ndarray:
    """Posterior similarity P[n, m] = mean_d [C_dn == C_dm] (float32, built by one-hot matmuls)."""
    C = np.asarray(C)
    dense, K = _dense_labels(C)
    N = C.shape[1]
    P = np.zeros((N, N), dtype=np.float32)
    for sl in _draw_chunks(K, max_cols):
        O = _one_hot_block(dense[sl], K[sl])
        P += O @ O.T
    P /= C.shape[0]
    return P


def _relabel_by_size(labels: np.ndarray) -> np.ndarray:
    """Relabel a partition 0..S-1 by decreasing cluster size (ties: first occurrence first)."""
    uniq, first, inv, counts = np.unique(labels, return_index=True, return_inverse=True,
                                         return_counts=True)
    order = np.lexsort((first, -counts))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[inv].astype(np.int64)


def dahl_losses(C: np.ndarray, max_cols: int = 4096) -> np.ndarray:
    """Least-squares loss sum_{n,m} (A_d - P)^2 of every draw d (Dahl 2006).

    Uses sum(A^2) = sum_s n_s^2, sum(A*P) = sum_s 1_s^T P 1_s and a constant sum(P^2), so no
    D x N x N array is formed: only P [N, N] and chunks of one-hot columns [N, <=max_cols].
    """
    C = np.asarray(C)
    if C.ndim != 2:
        raise ValueError(f"C must be [draws, scenes], got shape {C.shape}")
    P = similarity_matrix(C, max_cols)
    dense, K = _dense_labels(C)
    losses = np.empty(C.shape[0], dtype=np.float64)
    for sl in _draw_chunks(K, max_cols):
        O = _one_hot_block(dense[sl], K[sl])
        block_ap = np.einsum("nk,nk->k", (P @ O).astype(np.float64), O)  # 1_s^T P 1_s
        n_s = O.sum(axis=0, dtype=np.float64)
        owner = np.repeat(np.arange(sl.stop - sl.start), K[sl])
        sum_a = np.bincount(owner, weights=n_s ** 2, minlength=sl.stop - sl.start)
        sum_ap = np.bincount(owner, weights=block_ap, minlength=sl.stop - sl.start)
        losses[sl] = sum_a - 2.0 * sum_ap
    return losses + float(np.sum(P.astype(np.float64) ** 2))


def dahl_partition(C: np.ndarray, max_cols: int = 4096) -> tuple[int, np.ndarray]:
    """Dahl (2006) least-squares clustering of posterior draws ``C`` [D, N].

    Returns ``(best_index, partition)``: the draw minimising sum_{n,m}(A_d - P)^2 and its
    partition relabelled 0..S_hat-1 by decreasing cluster size.
    """
    C = np.asarray(C)
    best = int(np.argmin(dahl_losses(C, max_cols)))
    return best, _relabel_by_size(C[best])


def vi_losses(C: np.ndarray, max_cols: int = 4096) -> np.ndarray:
    """Lower bound of the posterior expected variation of information of every draw's partition
    (Wade & Ghahramani 2018, eq. 4.4 with Jensen's inequality), from the co-assignment matrix P:
    (1/N) sum_n [log2 |c(n)| - 2 log2 sum_{m in c(n)} P_nm + log2 sum_m P_nm]."""
    C = np.asarray(C)
    if C.ndim != 2:
        raise ValueError(f"C must be [draws, scenes], got shape {C.shape}")
    P = similarity_matrix(C, max_cols).astype(np.float64)
    dense, K = _dense_labels(C)
    const = np.log2(P.sum(axis=1))
    losses = np.empty(C.shape[0], dtype=np.float64)
    for sl in _draw_chunks(K, max_cols):
        O = _one_hot_block(dense[sl], K[sl]).astype(np.float64)  # [N, sum_k K_d]
        size = O.sum(axis=0)  # cluster sizes, one column per (draw, cluster)
        mass = P @ O  # [N, cols]: sum over the cluster's members of P_nm
        per_scene = (np.log2(np.maximum(size, 1.0)) - 2.0 * np.log2(np.maximum(mass, 1e-300))) * O
        owner = np.repeat(np.arange(sl.stop - sl.start), K[sl])
        totals = np.zeros((per_scene.shape[0], sl.stop - sl.start))
        np.add.at(totals.T, owner, per_scene.T)
        losses[sl] = np.mean(totals + const[:, None], axis=0)
    return losses


def vi_partition(C: np.ndarray, max_cols: int = 4096) -> tuple[int, np.ndarray]:
    """The posterior draw minimising the expected-VI bound (:func:`vi_losses`), relabelled by size.

    Binder's loss, which Dahl's least squares minimises, is known to over-split: a small concept that
    appears in about half of the draws is kept. VI does not reward such splinters (Wade & Ghahramani
    2018, section 4): on Experiment I with true words it returns the four concepts where Dahl kept a
    2-scene splinter (docs/model.md)."""
    C = np.asarray(C)
    best = int(np.argmin(vi_losses(C, max_cols)))
    return best, _relabel_by_size(C[best])


PARTITION_ESTIMATORS = {"vi": vi_partition, "dahl": dahl_partition}


# ---------------------------------------------------------------------------------------------
# Label alignment and averaging
# ---------------------------------------------------------------------------------------------

def _row_mode(values: np.ndarray, n_values: int) -> np.ndarray:
    """Most common value of each row of a non-negative int array [R, M] (ties: smallest)."""
    R = values.shape[0]
    flat = (values + n_values * np.arange(R)[:, None]).ravel()
    counts = np.bincount(flat, minlength=R * n_values).reshape(R, n_values)
    return np.argmax(counts, axis=1)


def align_labels(C: np.ndarray, partition: np.ndarray, n_labels: int) -> np.ndarray:
    """Per draw d and Dahl cluster k, the draw's label of k: mode of C[d, members of k]. [D, K]."""
    K = int(partition.max()) + 1
    return np.stack([_row_mode(C[:, partition == k], n_labels) for k in range(K)], axis=1)


def circular_mean(angles: np.ndarray, axis: int = 0) -> np.ndarray:
    """Circular mean atan2(mean sin, mean cos), wrapped to [0, 2*pi)."""
    m = np.arctan2(np.mean(np.sin(angles), axis=axis), np.mean(np.cos(angles), axis=axis))
    return np.mod(m, 2.0 * np.pi)


def _check_samples(samples: dict) -> dict[str, np.ndarray]:
    missing = [k for k in _REQUIRED if k not in samples]
    if missing:
        raise KeyError(f"posterior samples lack site(s) {missing}; need {list(_REQUIRED)}")
    s = {k: np.asarray(samples[k]) for k in _REQUIRED}
    D, N = s["C"].shape
    S = s["nu"].shape[1]
    for k, shape in (("pi", (D, N)), ("mu", (D,)), ("lam", (D,)), ("nu", (D, S)),
                     ("kappa", (D, S)), ("phi", (D, S, s["phi"].shape[-1])),
                     ("psi", (D, s["phi"].shape[-1]))):
        if s[k].shape != shape:
            raise ValueError(f"samples[{k!r}] has shape {s[k].shape}, expected {shape}")
    if s["C"].min() < 0 or s["C"].max() >= S:
        raise ValueError(f"samples['C'] must take values in 0..{S - 1} (nu has {S} slots)")
    return s


def point_estimate(samples: dict[str, np.ndarray], vocab, partition: str = "vi") -> PointEstimate:
    """Point estimate from flattened posterior draws (leading axis D).

    Label alignment: the partition is the posterior draw chosen by ``partition``: ``"vi"``
    (:func:`vi_partition`, default) or ``"dahl"`` (:func:`dahl_partition`).
    For each draw d and Dahl cluster k, the draw's label for k is the most common value of
    C[d, members of k] (:func:`align_labels`); the concept parameters of draw d at that label
    are then averaged over draws -- ``nu`` by circular mean, ``kappa`` and ``phi`` arithmetically.
    (Two Dahl clusters merged in some draw share that draw's parameters there.)  ``reference`` is
    the per-scene posterior mode of pi_n (eq. 7), ``weights`` the cluster sizes / N (N_s, eq. 16),
    and ``mu``, ``lam``, ``psi`` plain posterior means (eqs. 3, 4, 12).
    """
    s = _check_samples(samples)
    C = s["C"].astype(np.int64)
    D, N = C.shape
    S = s["nu"].shape[1]
    if partition not in PARTITION_ESTIMATORS:
        raise ValueError(f"partition: unknown estimator {partition!r} (choose from vi, dahl)")
    _, partition = PARTITION_ESTIMATORS[partition](C)
    lab = align_labels(C, partition, S)                        # [D, K]
    rows = np.arange(D)[:, None]
    pi = s["pi"].astype(np.int64)
    J = int(pi.max()) + 1
    vocab = tuple(vocab)
    if s["phi"].shape[-1] != len(vocab):
        raise ValueError(f"phi has {s['phi'].shape[-1]} words but vocab has {len(vocab)}")
    objects = {}
    if "C_O" in samples:
        objects = dict(object_table=object_word_table(samples),
                       object_category=_row_mode(np.asarray(samples["C_O"], np.int64).T,
                                                 np.asarray(samples["nu_O"]).shape[-1]))
    return PointEstimate(
        partition=partition,
        reference=_row_mode(pi.T, J),
        weights=np.bincount(partition).astype(np.float64) / N,
        mu=float(np.mean(s["mu"])),
        lam=float(np.mean(s["lam"])),
        nu=circular_mean(s["nu"][rows, lab], axis=0),
        kappa=np.mean(s["kappa"][rows, lab], axis=0),
        phi=np.mean(s["phi"][rows, lab], axis=0),
        psi=np.mean(s["psi"], axis=0),
        vocab=vocab,
        **objects,
    )


def object_word_joint(samples: dict[str, np.ndarray]) -> np.ndarray:
    """Per draw, p(w, O = o) up to a constant: sum_k nu^O_k omega_k[o] phi^O_k[w] -> [D, K, V]
    (eq. 25's sum; ``omega`` absent from the samples means the one-hot omega of section 6.1)."""
    phi_o, nu_o = np.asarray(samples["phi_O"], np.float64), np.asarray(samples["nu_O"], np.float64)
    k = nu_o.shape[-1]
    omega = np.asarray(samples["omega"], np.float64) if "omega" in samples else np.broadcast_to(np.eye(k), (len(nu_o), k, k))
    return np.einsum("dk,dko,dkv->dov", nu_o, omega, phi_o)


def object_word_table(samples: dict[str, np.ndarray]) -> np.ndarray:
    """p(w | O = o) of eq. (25) for every recognised category o, averaged over the draws -> [K, V].

    A sum over the categories k per draw (:func:`object_word_joint`), so the average is untouched
    by label switching of k (with the one-hot omega of section 6.1 there is none)."""
    joint = object_word_joint(samples)
    return np.mean(joint / np.maximum(joint.sum(axis=2, keepdims=True), 1e-300), axis=0)


def describe_object(estimate: PointEstimate, recognised) -> list[str]:
    """Eq. (25): the object word for each recognised category in ``recognised``."""
    if estimate.object_table is None:
        raise ValueError("describe_object: the estimate has no object words (learn with ReSCAM+O)")
    o = np.atleast_1d(np.asarray(recognised, np.int64))
    k = estimate.object_table.shape[0]
    if np.any((o < 0) | (o >= k)):
        raise ValueError(f"recognised: categories must be in 0..{k - 1}, got {o.tolist()}")
    return [estimate.vocab[int(i)] for i in np.argmax(estimate.object_table[o], axis=1)]


# ---------------------------------------------------------------------------------------------
# Location words from new relative locations (Appendix A)
# ---------------------------------------------------------------------------------------------

def log_vonmises(theta: np.ndarray, nu: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """log vM(theta | nu, kappa), stable for large kappa via i0e (eq. 2)."""
    return kappa * (np.cos(theta - nu) - 1.0) - np.log(2.0 * np.pi * i0e(kappa))


def log_normal(x: np.ndarray, mu: float, lam: float) -> np.ndarray:
    """log N(x | mu, 1/lam) (eq. 2)."""
    return 0.5 * (np.log(lam) - np.log(2.0 * np.pi)) - 0.5 * lam * (x - mu) ** 2


def location_word_posterior(estimate: PointEstimate, distance, angle) -> np.ndarray:
    """p(w | x') of eq. (24) for M relative locations, rows normalised: [M, V].

    p(w | x') ∝ sum_s phi_s[w] * N_s * N(l | mu, 1/lam) * vM(theta | nu_s, kappa_s), with the
    CRP term p(C = s | alpha) taken as the concept's data fraction N_s (``weights``).
    """
    dist = np.atleast_1d(np.asarray(distance, dtype=np.float64))
    ang = np.atleast_1d(np.asarray(angle, dtype=np.float64))
    dist, ang = np.broadcast_arrays(dist.ravel(), ang.ravel())
    with np.errstate(divide="ignore"):
        log_r = (np.log(estimate.weights)[None, :]
                 + log_normal(dist, estimate.mu, estimate.lam)[:, None]
                 + log_vonmises(ang[:, None], estimate.nu[None, :], estimate.kappa[None, :]))
    log_r -= np.max(log_r, axis=1, keepdims=True)                 # the N(l) term cancels here
    p = np.exp(log_r) @ estimate.phi
    return p / p.sum(axis=1, keepdims=True)


def describe(estimate: PointEstimate, distance, angle) -> list[str]:
    """The location word argmax_w p(w | x') of eq. (24) for each relative location."""
    post = location_word_posterior(estimate, distance, angle)
    return [estimate.vocab[int(i)] for i in np.argmax(post, axis=1)]
