"""Boundary / token F with alignment, and best PAR against a lexicon (rescam.evaluation.segmentation)."""

import pytest

from rescam.evaluation.segmentation import (align_positions, best_par, par_coverage, segmentation_counts,
                                            segmentation_scores)
from rescam.lexicon.phonemes import phoneme_accuracy


def T(*words):
    return [tuple(w) for w in words]


def test_error_free_scores_are_the_usual_ones():
    ref = ["kokowa", "mae", "dane"]
    assert segmentation_scores([ref], [ref]).boundary_f == 1.0
    s = segmentation_scores([["ko", "kowa", "maedane"]], [ref])
    # boundaries: hyp {2, 6}, true {6, 9} -> P = R = 1/2; tokens: none of ko, kowa, maedane is right
    assert (s.boundary_precision, s.boundary_recall) == (0.5, 0.5)
    assert s.token_f == 0.0
    s = segmentation_scores([["kokowa", "maedane"]], [ref])
    assert s.boundary_precision == 1.0 and s.boundary_recall == 0.5
    assert s.token_precision == 0.5 and s.token_recall == pytest.approx(1 / 3)


def test_alignment_intervals():
    # hypothesis lacks reference 'c': the gap before 'd' may stand for position 2 or 3
    assert align_positions("abd", "abcd") == [(0, 0), (1, 1), (2, 3), (4, 4)]
    # hypothesis has an extra 'x': both gaps around it land before reference 'c'
    assert align_positions("abxcd", "abcd")[2:4] == [(2, 2), (2, 2)]


def test_boundaries_survive_recognition_errors():
    ref = T("ab", "cd")
    assert segmentation_counts(T("ab", "xd"), ref)["correct_boundaries"] == 1       # substitution
    assert segmentation_counts(T("ab", "xcd"), ref)["correct_tokens"] == 2          # insertion
    assert segmentation_counts(T("ab", "d"), ref)["correct_boundaries"] == 1        # deletion after
    assert segmentation_counts(T("a", "d"), T("abc", "d"))["correct_boundaries"] == 1  # deletion before
    assert segmentation_counts(T("abc", "d"), ref)["correct_boundaries"] == 0       # wrong place


def test_one_to_one_matching():
    # two hypothesis boundaries inside inserted material map to one reference gap: one counts
    c = segmentation_counts(T("ab", "x", "cd"), T("ab", "cd"))
    assert c["hyp_boundaries"] == 2 and c["correct_boundaries"] == 1


def test_best_par_matches_phoneme_accuracy():
    lex = ["mai", "ushiro", "hidai", "mae"]
    assert best_par("mae", lex) == (1.0, "mae")
    par, entry = best_par("hidari", lex)
    assert entry == "hidai" and par == phoneme_accuracy("hidai", "hidari")
    assert best_par("migi", []) == (0.0, None)
    cov = par_coverage(["mae", "migi"], [lex, ["migi"], ["mai"]])
    assert cov["mae"]["n_lists"] == 1            # PAR(mai, mae) = 2/3 < 0.8
    assert cov["migi"]["n_lists"] == 1 and cov["migi"]["max_par"] == 1.0


def test_mismatched_corpora_raise():
    with pytest.raises(ValueError, match="2 hypothesis utterances for 1"):
        segmentation_scores([["a"], ["a"]], [["a"]])
