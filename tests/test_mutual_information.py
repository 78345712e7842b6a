"""Eq. (16), the list-selection criterion of Algorithm 1 step (iii)."""

import numpy as np
import pytest

from rescam.inference.mutual_information import (mutual_information, mutual_information_draws, plugin_mutual_information,
                                                 type_mutual_information)


def _loop_eq16(C, z, phi, words):
    """Eq. (16) written term by term, as in the paper."""
    N = len(C)
    share = {s: np.mean(C == s) for s in set(C.tolist())}
    total = 0.0
    for n in range(N):
        w = words[n, z[n]]
        marginal = sum(phi[s, w] * share[s] for s in share)
        for s in share:
            total += phi[s, w] * share[s] * np.log(phi[s, w] / marginal)
    return total


def test_matches_term_by_term_formula():
    rng = np.random.default_rng(0)
    D, N, S, V, T = 5, 12, 4, 7, 3
    C = rng.integers(0, S, (D, N))
    z = rng.integers(0, T, (D, N))
    phi = rng.dirichlet(np.ones(V), (D, S))
    words = rng.integers(0, V, (N, T))
    got = mutual_information_draws(C, z, phi, words)
    want = [_loop_eq16(C[d], z[d], phi[d], words) for d in range(D)]
    np.testing.assert_allclose(got, want, rtol=1e-10)


def test_zero_when_words_do_not_depend_on_concepts():
    """All concepts with one word distribution: phi_sn / sum_s' phi_s'n N_s' = 1, so I^R = 0."""
    rng = np.random.default_rng(1)
    C = rng.integers(0, 3, (1, 20))
    phi = np.tile(rng.dirichlet(np.ones(6)), (1, 3, 1))
    words = rng.integers(0, 6, (20, 2))
    assert mutual_information(C, np.zeros((1, 20), int), phi, words) == pytest.approx(0.0, abs=1e-12)


def test_one_word_per_concept_gives_share_entropy_per_scene():
    """phi_s one-hot on concept s's own word: each scene contributes N_s log(1 / N_s)."""
    C = np.array([[0] * 6 + [1] * 3 + [2] * 3])
    words = C.T.copy()                             # scene n says the word of its concept
    phi = np.eye(3)[None]
    share = np.array([0.5, 0.25, 0.25])
    want = sum(share[c] * np.log(1 / share[c]) for c in C[0])
    assert mutual_information(C, np.zeros((1, 12), int), phi, words) == pytest.approx(want, rel=1e-12)


def test_invariant_to_label_switching_and_empty_concepts():
    rng = np.random.default_rng(2)
    C = rng.integers(0, 3, (1, 15))
    phi = rng.dirichlet(np.ones(5), (1, 5))        # concepts 3, 4 are empty
    words = rng.integers(0, 5, (15, 2))
    z = rng.integers(0, 2, (1, 15))
    perm = np.array([4, 2, 0, 1, 3])               # new label of old label s
    C2 = perm[C]
    phi2 = np.empty_like(phi)
    phi2[0, perm] = phi[0]
    assert mutual_information(C2, z, phi2, words) == pytest.approx(mutual_information(C, z, phi, words))
    phi3 = phi.copy()
    phi3[0, 3:] = rng.dirichlet(np.ones(5), 2)     # what empty concepts hold does not matter
    assert mutual_information(C, z, phi3, words) == pytest.approx(mutual_information(C, z, phi, words))


def test_consistent_words_score_higher_than_split_words():
    """The reason for step (iii): a list that spells each location word one way beats a list in
    which recognition errors split one word into two spellings across scenes."""
    C = np.repeat(np.arange(2), 10)[None]
    good = C.T.copy()                                          # words 0, 1
    bad = good.copy()
    bad[::2, 0] += 2                                           # every other scene: spellings 2, 3
    def phi_for(words):
        counts = np.full((2, 4), 0.1)
        np.add.at(counts, (C[0], words[:, 0]), 1.0)
        return (counts / counts.sum(1, keepdims=True))[None]
    z = np.zeros((1, 20), int)
    assert mutual_information(C, z, phi_for(good), good) > mutual_information(C, z, phi_for(bad), bad)


# --------------------------------------------------------------------------- the other readings
# (iterative.selection = "types" / "plugin"; not the paper's, see the module docstring)

def test_plugin_matches_sklearn_mutual_info_score():
    """The plug-in MI of the scenes' (C_n, w_{n z_n}) pairs is the contingency-table MI in nats
    that scikit-learn computes, averaged over draws."""
    from sklearn.metrics import mutual_info_score

    rng = np.random.default_rng(3)
    D, N, S, V, T = 4, 30, 3, 6, 2
    C, z = rng.integers(0, S, (D, N)), rng.integers(0, T, (D, N))
    words = rng.integers(0, V, (N, T))
    want = np.mean([mutual_info_score(C[d], words[np.arange(N), z[d]]) for d in range(D)])
    assert plugin_mutual_information(C, z, words, V) == pytest.approx(want, rel=1e-10)


def test_types_is_the_mi_of_the_share_weighted_phi_table():
    """types: p(w, s) proportional to N_s phi_s(w) over the real words; padding is left out, and
    for one-hot phi on each concept's own word it is the entropy of the shares."""
    C = np.array([[0] * 6 + [1] * 3 + [2] * 3])
    phi = np.concatenate([np.eye(3), np.zeros((3, 2))], axis=1)[None]   # 2 padding columns
    phi[0, :, 3:] = 0.5                                                 # mass on padding: ignored
    real = np.array([True, True, True, False, False])
    share = np.array([0.5, 0.25, 0.25])
    assert type_mutual_information(C, phi, real) == pytest.approx(-np.sum(share * np.log(share)), rel=1e-12)
    rng = np.random.default_rng(4)
    phi = rng.dirichlet(np.ones(4), (1, 3))
    joint = share[:, None] * phi[0]
    want = np.sum(joint * np.log(joint / (joint.sum(1, keepdims=True) * joint.sum(0, keepdims=True))))
    assert type_mutual_information(C, phi, np.ones(4, bool)) == pytest.approx(want, rel=1e-10)


def test_other_readings_ignore_variants_that_eq16_penalises():
    """Why the readings differ (docs/algorithm1.md): a concept whose tokens spread over two
    spellings no other concept uses loses eq. (16) but not the plug-in MI, which only asks how
    well the word tells the concept."""
    C = np.repeat(np.arange(2), 10)[None]
    one = C.T.copy()                                           # words 0, 1
    variants = one.copy()
    variants[::2, 0] += 2                                      # concept 0: spellings 0 and 2; 1: 1 and 3
    z = np.zeros((1, 20), int)
    def phi_for(words):
        counts = np.full((2, 4), 0.1)
        np.add.at(counts, (C[0], words[:, 0]), 1.0)
        return (counts / counts.sum(1, keepdims=True))[None]
    assert mutual_information(C, z, phi_for(variants), variants) < mutual_information(C, z, phi_for(one), one)
    assert plugin_mutual_information(C, z, variants, 4) == pytest.approx(plugin_mutual_information(C, z, one, 4))
    assert plugin_mutual_information(C, z, one, 4) == pytest.approx(np.log(2))


def test_plugin_mask_drops_scenes_from_each_draws_table():
    """ReSCAM+O's object half (``object_plugin_mutual_information``): scenes without an object
    word (z^O = z^R) are left out of each draw's (C^O, w_{n z^O_n}) table, and the rest is the
    contingency MI scikit-learn gives on the kept scenes alone."""
    from sklearn.metrics import mutual_info_score

    from rescam.inference.mutual_information import object_plugin_mutual_information

    rng = np.random.default_rng(5)
    D, N, K, V, T = 3, 40, 4, 9, 3
    C_O, z_O, z = rng.integers(0, K, (D, N)), rng.integers(0, T, (D, N)), rng.integers(0, T, (D, N))
    words = rng.integers(0, V, (N, T))
    keep = z_O != z
    want = np.mean([mutual_info_score(C_O[d][keep[d]], words[np.arange(N), z_O[d]][keep[d]]) for d in range(D)])
    got = object_plugin_mutual_information(C_O, z_O, z, words, V)
    assert got == pytest.approx(want, rel=1e-10)
    assert got != pytest.approx(plugin_mutual_information(C_O, z_O, words, V))   # the mask matters here
