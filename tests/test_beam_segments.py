"""experiments/beam_segments.py: the counts behind its table, on hand-made linear lattices."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from rescam.lexicon.phonemes import romaji_to_phonemes
from rescam.lexicon.pipeline import syllable_units, text_units
from rescam.lexicon.segments import Vocabulary, corpus_segments, text_lattice

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "beam_segments.py"
_spec = importlib.util.spec_from_file_location("beam_segments", _PATH)
beam_segments = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(beam_segments)


def _corpus(texts, max_units):
    vocab = Vocabulary(syllable_units())
    lats = [text_lattice(u, f"u{i}") for i, u in enumerate(text_units(texts, "syllable"))]
    return corpus_segments(lats, vocab, max_units=max_units, max_paths=24), vocab


def test_a_word_counts_as_a_segment_only_where_its_spelling_is_one():
    said = [["pasokoN", "no", "mae"], ["kokowa", "mae"], ["pasokoN", "yori", "migi"]]
    spoken = ["pasokoN no mae", "kokowa mae", "pasoko yori migi"]      # scene 2 misheard
    best = [" ".join(romaji_to_phonemes("".join(t.split()))) for t in spoken]
    words = ("pasokoN", "mae", "migi")
    corpus, vocab = _corpus(spoken, max_units=8)
    got = beam_segments.count(said, best, corpus, vocab, words)
    # [scenes saying it, 1-best right, 1-best right and a segment, a segment]
    assert got == {"pasokoN": [2, 1, 1, 1], "mae": [2, 2, 2, 2], "migi": [1, 1, 1, 1]}
    # four syllables (pa so ko N) cannot be one segment of at most three units
    short, vocab3 = _corpus(spoken, max_units=3)
    got3 = beam_segments.count(said, best, short, vocab3, words)
    assert got3["pasokoN"] == [2, 1, 0, 0] and got3["mae"] == [2, 2, 2, 2]
    assert len(beam_segments.word_units("pasokoN", vocab)) == 4


def test_table_reads_each_cell_as_segment_share_given_a_right_1_best_then_over_all():
    res = {"words": ("mae",), "counts": {24: {"mae": [4, 2, 1, 3]}}, "segments": {24: 10.0}}
    lines = beam_segments.table(res).splitlines()
    assert lines[2] == "| 24 | 0.50 / 0.75 | 10 |" and lines[3] == "| (1-best right / scenes) | 2 / 4 | |"


def test_density_reaches_the_recognizer_a_single_path_lattice_spells_a_word_only_where_its_1_best_does():
    # density 1: one arc per slot, so every segment is a piece of the 1-best and a word is a
    # segment only where the 1-best spells it (counts [2] == [3]); at the default 1.5 the
    # competitors let some scene spell a word its 1-best gets wrong ([3] > [2] for some word),
    # which is the difference --density exists to measure
    single = beam_segments.run(1, [900], [24], density=1.0)["counts"][24]
    default = beam_segments.run(1, [900], [24])["counts"][24]
    assert all(c[2] == c[3] for c in single.values())
    assert any(c[3] > c[2] for c in default.values())
    # the scenes and their 1-best strings do not depend on the density
    assert all(single[w][:2].tolist() == default[w][:2].tolist() for w in single)
