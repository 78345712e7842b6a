"""Step (iii) by consensus (rescam.inference.consensus): the agreement between lists, the
minimum-Bayes-risk choice, and eq. (16) breaking ties."""

import numpy as np
import pytest

from rescam.inference.consensus import agreement_matrix, consensus_scores, select_by_consensus


def test_agreement_is_the_share_of_scenes_with_the_same_spelling():
    lists = [["hidari", "mae", "migi", "hidari"],
             ["hida", "mae", "migi", "hida"],
             ["hidari", "mae", "mi", "hidari"]]
    A = agreement_matrix(lists)
    assert A.shape == (3, 3) and np.allclose(np.diag(A), 1.0)
    assert A[0, 1] == A[1, 0] == pytest.approx(0.5) and A[0, 2] == pytest.approx(0.75)
    assert A[1, 2] == pytest.approx(0.25)
    assert np.allclose(consensus_scores(lists), [(1 + 0.5 + 0.75) / 3, (1 + 0.5 + 0.25) / 3, (1 + 0.75 + 0.25) / 3])


def test_the_majority_list_wins_even_where_eq16_prefers_the_fragment():
    """Seven lists read 'hidari', three read 'hida' (trial 4 of experiment1_deletions had 7 of
    10); eq. (16) scores a 'hida' list highest, consensus still picks a 'hidari' list, and among
    the 'hidari' lists (tied) the one eq. (16) scores highest."""
    scenes = ["mae", "migi", "ushiro"]
    lists = [scenes + ["hidari"] * 3] * 7 + [scenes + ["hida"] * 3] * 3
    eq16 = np.array([7.3, 8.0, 9.9, 7.5, 8.1, 8.2, 7.9, 10.5, 9.0, 8.8])
    a = consensus_scores(lists)
    assert np.allclose(a[:7], 1 - 3 / 6 * 3 / 10) and np.allclose(a[7:], 1 - 3 / 6 * 7 / 10)
    k = select_by_consensus(a, eq16)
    assert k == 2 and int(np.argmax(eq16)) == 7


def test_object_words_count_half():
    loc = [["a", "b"], ["a", "b"], ["a", "c"]]
    obj = [["x", "y"], ["z", "w"], ["z", "w"]]
    both = consensus_scores(loc, obj)
    assert np.allclose(both, (consensus_scores(loc) + consensus_scores(obj)) / 2)
    assert select_by_consensus(both, [0.0, 0.0, 5.0]) == 1     # the only list near both majorities
    assert np.allclose(both, [(1 + 1 + 0.5) / 6 + (1 + 0 + 0) / 6, (1 + 1 + 0.5) / 6 + (1 + 1 + 0) / 6,
                              (1 + 0.5 + 0.5) / 6 + (1 + 1 + 0) / 6])


def test_one_list_and_bad_input():
    assert consensus_scores([["a", "b"]]).tolist() == [1.0]
    with pytest.raises(ValueError, match="consensus: the lists have different numbers of scenes"):
        agreement_matrix([["a"], ["a", "b"]])
    with pytest.raises(ValueError, match="consensus: no word lists"):
        agreement_matrix([])
    with pytest.raises(ValueError, match="consensus: 2 agreements for 3 scores"):
        select_by_consensus(np.ones(2), [1.0, 2.0, 3.0])


def test_weighted_consensus_moves_from_the_majority_towards_eq16():
    """Trial 19 of experiment1_consensus, in small: eight lists glue 'wa' onto 'mae' (eq. 16
    about 7.5 nats each), two keep 'mae' (10.4). Equal weights keep the glue; weights exp(I_j)
    (one nat per nat) pick a 'mae' list, the one eq. (16) prefers of the two identical ones; the
    weighted agreement is the formula of the module docstring, computed here by hand."""
    lists = [["wamae", "migi"]] * 8 + [["mae", "migi"]] * 2
    eq16 = np.array([7.0, 7.3, 7.5, 7.6, 7.7, 7.8, 8.0, 8.4, 10.3, 10.5])
    assert select_by_consensus(consensus_scores(lists), eq16) == 7          # the glued majority
    a = consensus_scores(lists, scores=eq16, weight=1.0)
    p = np.exp(eq16 - eq16.max())
    A = agreement_matrix(lists)
    for k in range(10):
        assert a[k] == pytest.approx(sum(p[j] * A[k, j] for j in range(10)) / p.sum())
    assert a[8] == a[9] and a[0] == a[7]           # identical lists tie exactly
    assert select_by_consensus(a, eq16) == 9
    assert np.allclose(consensus_scores(lists, scores=eq16, weight=0.0), consensus_scores(lists))
    with pytest.raises(ValueError, match="consensus: a weight needs one score per list"):
        consensus_scores(lists, weight=1.0)
    with pytest.raises(ValueError, match="consensus: the weight must be finite and >= 0"):
        consensus_scores(lists, scores=eq16, weight=-1.0)


def test_config_names_the_consensus_keys():
    from rescam.config import ConfigError, load_config

    cfg = load_config(None, {"iterative.selection": "consensus", "iterative.consensus_weight": 1.0})
    assert cfg.iterative.consensus_weight == 1.0
    with pytest.raises(ConfigError, match="iterative.consensus_weight needs iterative.selection = 'consensus'"):
        load_config(None, {"iterative.consensus_weight": 1.0})
    with pytest.raises(ConfigError, match="iterative.consensus_weight"):
        load_config(None, {"iterative.selection": "consensus", "iterative.consensus_weight": -1.0})
    with pytest.raises(ConfigError, match="iterative.selection"):
        load_config(None, {"iterative.selection": "majority"})
