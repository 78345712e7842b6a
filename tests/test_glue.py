"""Glued location words split by the concept they share (rescam.inference.glue)."""

from __future__ import annotations

import pytest

from rescam.inference.glue import glued_splits, split_glued

# Experiment II's shape: 'OBJ no LOC' / 'OBJ yori LOC'; the 'no' scenes of concept 0 glue 'no'
# onto 'hidari', its 'yori' scenes do not; concept 1 ('mae') keeps 'no' apart.
SENTENCES = [
    ["kokowa", "tsukue", "nohidari", "desu"],
    ["pasokoN", "nohidari", "dane"],
    ["seNpuuki", "yori", "hidari", "dayo"],
    ["terebi", "no", "hidari"],
    ["terebi", "no", "mae", "dane"],
    ["tsukue", "no", "mae"],
    ["kokowa", "pasokoN", "yori", "mae"],
]
LOCATION = ["nohidari", "nohidari", "hidari", "hidari", "mae", "mae", "mae"]
CONCEPTS = [0, 0, 0, 0, 1, 1, 1]


def test_the_function_word_is_split_off_where_the_concept_has_the_bare_word():
    assert glued_splits(LOCATION, CONCEPTS, SENTENCES, 1) == {"nohidari": ("no", "hidari")}
    sentences, loc, splits = split_glued(SENTENCES, LOCATION, CONCEPTS, 1)
    assert sentences[0] == ["kokowa", "tsukue", "no", "hidari", "desu"]
    assert sentences[1] == ["pasokoN", "no", "hidari", "dane"]
    assert sentences[2:] == SENTENCES[2:]
    assert loc == ["hidari"] * 4 + ["mae"] * 3
    assert splits == {"nohidari": ("no", "hidari")}


def test_an_affix_needs_min_utterances_in_each_of_two_concepts():
    # 'no' stands alone in 1 utterance of concept 0 and 2 of concept 1: enough at 1, not at 2
    assert glued_splits(LOCATION, CONCEPTS, SENTENCES, 2) == {}
    # in one concept only, it is a piece of that concept's word, not a concept-independent word
    assert glued_splits(LOCATION, [0, 0, 0, 0, 0, 0, 0], SENTENCES, 1) == {}


def test_a_word_of_another_concept_is_no_reason_to_split():
    # 'hidari' is concept 1's word here, so 'nohidari' (concept 0) stays whole
    concepts = [0, 0, 1, 1, 1, 0, 1]
    assert "nohidari" not in glued_splits(LOCATION, concepts, SENTENCES, 1)


def test_object_words_and_pieces_stay_whole():
    # 'hida' + 'ri': 'ri' is a location word of the concept, but 'hida' only stands alone in
    # concept 0's utterances; 'pasokoN' contains no location word and is no scene's location word
    sentences = [["pasokoN", "no", "hidari"], ["hida", "ri"], ["hida", "ri"], ["no", "mae"], ["yori", "mae"]]
    loc = ["hidari", "ri", "ri", "mae", "mae"]
    assert glued_splits(loc, [0, 0, 0, 1, 1], sentences, 1) == {}


def test_suffixes_and_nested_glue():
    # 'maewa' = 'mae' + 'wa', and 'nomaewa' = 'no' + 'maewa' = 'no' + 'mae' + 'wa'
    sentences = [["no", "maewa"], ["nomaewa"], ["yori", "mae", "wa"], ["kokowa", "no", "migi", "wa"],
                 ["yori", "migi", "wa"]]
    loc = ["maewa", "nomaewa", "mae", "migi", "migi"]
    splits = glued_splits(loc, [0, 0, 0, 1, 1], sentences, 1)
    assert splits == {"maewa": ("mae", "wa"), "nomaewa": ("no", "maewa")}
    out, words, _ = split_glued(sentences, loc, [0, 0, 0, 1, 1], 1)
    assert out[:2] == [["no", "mae", "wa"], ["no", "mae", "wa"]]
    assert words[:3] == ["mae", "mae", "mae"]


def test_lengths_must_agree():
    with pytest.raises(ValueError, match="location_words, partition, sentences"):
        glued_splits(LOCATION, CONCEPTS[:-1], SENTENCES)
