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
    assert np.allclose(consensus_scores(lists), [(0.5 + 0.75) / 2, (0.5 + 0.25) / 2, (0.75 + 0.25) / 2])


def test_the_majority_list_wins_even_where_eq16_prefers_the_fragment():
    """Seven lists read 'hidari', three read 'hida' (trial 4 of experiment1_deletions had 7 of
    10); eq. (16) scores a 'hida' list highest, consensus still picks a 'hidari' list, and among
    the 'hidari' lists (tied) the one eq. (16) scores highest."""
    scenes = ["mae", "migi", "ushiro"]
    lists = [scenes + ["hidari"] * 3] * 7 + [scenes + ["hida"] * 3] * 3
    eq16 = np.array([7.3, 8.0, 9.9, 7.5, 8.1, 8.2, 7.9, 10.5, 9.0, 8.8])
    a = consensus_scores(lists)
    assert np.allclose(a[:7], 1 - 3 / 6 * 3 / 9) and np.allclose(a[7:], 1 - 3 / 6 * 7 / 9)
    k = select_by_consensus(a, eq16)
    assert k == 2 and int(np.argmax(eq16)) == 7


def test_object_words_count_half():
    loc = [["a", "b"], ["a", "b"], ["a", "c"]]
    obj = [["x", "y"], ["z", "w"], ["z", "w"]]
    both = consensus_scores(loc, obj)
    assert np.allclose(both, (consensus_scores(loc) + consensus_scores(obj)) / 2)
    assert select_by_consensus(both, [0.0, 0.0, 5.0]) == 1     # the only list near both majorities


def test_one_list_and_bad_input():
    assert consensus_scores([["a", "b"]]).tolist() == [1.0]
    with pytest.raises(ValueError, match="consensus: the lists have different numbers of scenes"):
        agreement_matrix([["a"], ["a", "b"]])
    with pytest.raises(ValueError, match="consensus: no word lists"):
        agreement_matrix([])
    with pytest.raises(ValueError, match="consensus: 2 agreements for 3 scores"):
        select_by_consensus(np.ones(2), [1.0, 2.0, 3.0])
