import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from rescam.inference.estimate import (
    circular_mean, dahl_losses, dahl_partition, describe, location_word_posterior,
    point_estimate, similarity_matrix,
)

SIZES = (30, 20, 15, 10)
NU = np.array([0.05, np.pi / 2, np.pi, 3 * np.pi / 2])  # concept 0 straddles 0 / 2pi
VOCAB = ("mae", "ushiro", "migi", "hidari", "kokowa", "dane")


def _truth():
    return np.repeat(np.arange(len(SIZES)), SIZES)


def _samples(D=200, S=6, seed=0):
    """Label-switched draws: per draw a random permutation of labels, 10% split a singleton."""
    rng = np.random.default_rng(seed)
    true = _truth()
    N, K, V = len(true), len(SIZES), len(VOCAB)
    C = np.empty((D, N), int)
    nu = rng.uniform(0, 2 * np.pi, (D, S))
    kappa = rng.uniform(1, 3, (D, S))
    phi = rng.dirichlet(np.ones(V), (D, S))
    for d in range(D):
        perm = rng.permutation(S)
        C[d] = perm[true]
        if d % 10 == 3:                              # transient singleton on a spare label
            C[d, rng.integers(N)] = perm[K]
        for k in range(K):
            nu[d, perm[k]] = np.mod(NU[k] + rng.normal(0, 0.1), 2 * np.pi)
            kappa[d, perm[k]] = 14.0 + rng.normal(0, 0.5)
            phi[d, perm[k]] = np.full(V, 0.02)
            phi[d, perm[k], k] = 1 - 0.02 * (V - 1)
    pi = np.tile(rng.integers(0, 3, N), (D, 1))
    pi[::7, 0] = (pi[::7, 0] + 1) % 3                # a minority of draws disagree
    return dict(C=C, pi=pi, mu=rng.normal(1, 0.01, D), lam=rng.normal(25, 0.1, D),
                nu=nu, kappa=kappa, phi=phi, psi=rng.dirichlet(np.ones(V), D))


def test_similarity_matrix_small():
    C = np.array([[0, 0, 1], [2, 1, 1]])
    P = similarity_matrix(C)
    np.testing.assert_allclose(P, [[1, .5, 0], [.5, 1, .5], [0, .5, 1]])


def test_dahl_losses_match_bruteforce():
    rng = np.random.default_rng(1)
    C = rng.integers(0, 3, (15, 9))
    A = (C[:, :, None] == C[:, None, :]).astype(float)
    brute = ((A - A.mean(0)) ** 2).sum(axis=(1, 2))
    np.testing.assert_allclose(dahl_losses(C, max_cols=7), brute, atol=1e-4)


def test_dahl_recovers_partition_under_label_switching():
    s = _samples()
    best, part = dahl_partition(s["C"])
    assert best % 10 != 3                            # not a draw with a singleton
    assert adjusted_rand_score(_truth(), part) == 1.0
    assert part.max() == 3
    np.testing.assert_array_equal(np.bincount(part), SIZES)   # relabelled by decreasing size
    np.testing.assert_array_equal(part, _truth())


def test_point_estimate_aligns_labels():
    s = _samples()
    est = point_estimate(s, VOCAB)
    # circular mean across the 0 / 2pi boundary for concept 0
    d = np.angle(np.exp(1j * (est.nu - NU)))
    assert np.all(np.abs(d) < 0.05)
    np.testing.assert_allclose(est.kappa, 14.0, atol=0.3)
    assert est.location_words == ("mae", "ushiro", "migi", "hidari")
    np.testing.assert_allclose(est.weights, np.array(SIZES) / sum(SIZES))
    np.testing.assert_array_equal(est.reference, s["pi"][1])
    assert est.phi.shape == (4, len(VOCAB)) and est.psi.shape == (len(VOCAB),)
    assert est.mu == pytest.approx(1.0, abs=0.01)
    with pytest.raises(Exception):
        est.mu = 2.0                                 # frozen


def test_point_estimate_missing_site():
    s = _samples(D=20)
    del s["psi"]
    with pytest.raises(KeyError, match="psi"):
        point_estimate(s, VOCAB)


def test_circular_mean_wraps():
    m = circular_mean(np.array([0.1, 2 * np.pi - 0.1, 0.2]))
    assert abs(np.angle(np.exp(1j * (m - 0.2 / 3)))) < 1e-3      # near 0, not near pi
    assert 0.0 <= m < 2 * np.pi


def test_eq24_picks_word_near_each_concept():
    est = point_estimate(_samples(), VOCAB)
    rng = np.random.default_rng(3)
    for k, word in enumerate(VOCAB[:4]):
        ang = np.mod(NU[k] + rng.normal(0, 0.15, 20), 2 * np.pi)
        assert describe(est, rng.normal(1, 0.2, 20), ang) == [word] * 20
    post = location_word_posterior(est, 1.0, NU)
    assert post.shape == (4, len(VOCAB))
    np.testing.assert_allclose(post.sum(1), 1.0)


def test_eq24_stable_for_huge_kappa():
    est = point_estimate(_samples(D=30), VOCAB)
    est = type(est)(**{**est.__dict__, "kappa": np.full(4, 1e4)})
    post = location_word_posterior(est, [1.0, 50.0], [np.pi / 2 + 0.3, np.pi])
    assert np.all(np.isfinite(post))
    assert describe(est, [1.0, 50.0], [np.pi / 2 + 0.3, np.pi]) == ["ushiro", "migi"]


def test_vi_losses_equal_the_brute_force_bound():
    """vi_losses against the Wade & Ghahramani (2018) bound written out with N x N matrices."""
    from rescam.inference.estimate import similarity_matrix, vi_losses

    rng = np.random.default_rng(0)
    C = rng.integers(0, 4, (50, 20))
    C[:, :10] = 0
    P = similarity_matrix(C).astype(np.float64)
    brute = [np.mean(np.log2((c[:, None] == c).sum(1)) - 2 * np.log2(((c[:, None] == c) * P).sum(1))
                     + np.log2(P.sum(1))) for c in C]
    assert np.allclose(vi_losses(C), brute, atol=1e-6)


def test_vi_drops_a_splinter_that_dahl_keeps():
    """A 2-scene splinter in 60% of the draws: Binder/Dahl keeps it (pairs split 60% of the time cost
    less split), VI merges it; both see through label permutations."""
    from rescam.inference.estimate import dahl_partition, vi_partition

    rng = np.random.default_rng(1)
    C = np.tile(np.repeat(np.arange(4), 20), (200, 1))
    split = rng.random(200) < 0.6
    C[split, :2] = 4
    C = np.stack([rng.permutation(6)[c] for c in C])
    assert len(set(dahl_partition(C)[1])) == 5
    _, part = vi_partition(C)
    assert len(set(part)) == 4
    assert adjusted_rand_score(np.repeat(np.arange(4), 20), part) == 1.0
