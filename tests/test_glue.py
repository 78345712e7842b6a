"""Glued location words split by the concept they share (rescam.inference.glue)."""

from __future__ import annotations

import pytest

from rescam.inference.glue import free_words, glued_splits, merge_split, split_glued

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


def test_free_words_of_another_list_split_this_one():
    # this list never says 'no' alone, so by itself it has no reason to split 'nomae'; another
    # list of the same corpus does ('no' alone in two concepts): iterative.final_unglue_scope = "lists"
    sentences = [["terebi", "nomae"], ["tsukue", "nomae"], ["pasokoN", "yori", "mae"], ["seNpuuki", "yori", "mae"],
                 ["terebi", "nomigi"], ["tsukue", "yori", "migi"]]
    loc, concepts = ["nomae", "nomae", "mae", "mae", "nomigi", "migi"], [0, 0, 0, 0, 1, 1]
    assert "no" not in free_words(sentences, concepts, 1)
    assert glued_splits(loc, concepts, sentences, 1) == {}
    other = [["terebi", "no", "mae"], ["tsukue", "no", "migi"]]
    free = free_words(other, [0, 1], 1)
    assert "no" in free
    assert glued_splits(loc, concepts, sentences, 1, free) == {"nomae": ("no", "mae"), "nomigi": ("no", "migi")}


def test_min_count_keeps_a_stray_rest_from_splitting():
    # 'nomae' = 'noma' + 'e' (both 'noma', said once, and 'e', free) or 'no' + 'mae' (said often);
    # without min_count the longer rest wins, with min_count 2 only 'mae' may be the rest
    sentences = [["terebi", "nomae"], ["no", "mae"], ["no", "mae"], ["noma"], ["e", "x"], ["e", "y"],
                 ["no", "migi"], ["e", "migi"]]
    loc = ["nomae", "mae", "mae", "noma", "mae", "mae", "migi", "migi"]
    concepts = [0, 0, 0, 0, 0, 0, 1, 1]
    assert glued_splits(loc, concepts, sentences, 1) == {"nomae": ("noma", "e")}
    assert glued_splits(loc, concepts, sentences, 1, min_count=2) == {"nomae": ("no", "mae")}


# Object words of two categories, 'pasokoN' cut as 'paso koN' in every one of its scenes
CUT = [["kokowa", "paso", "koN", "no", "mae"], ["paso", "koN", "yori", "migi"], ["paso", "koN", "no", "hidari"],
       ["terebi", "no", "mae"], ["kokowa", "terebi", "yori", "migi"], ["terebi", "no", "hidari"]]
CUT_OBJECTS, CATEGORIES = ["paso"] * 3 + ["terebi"] * 3, [0, 0, 0, 1, 1, 1]
CUT_LOCATION = ["mae", "migi", "hidari", "mae", "migi", "hidari"]


def test_an_object_word_cut_in_two_is_joined_with_its_categorys_neighbour():
    out, obj, pairs = merge_split(CUT, CUT_OBJECTS, CATEGORIES, 2, exclude=CUT_LOCATION)
    assert pairs == {("paso", "koN")}
    assert out[:3] == [["kokowa", "pasokoN", "no", "mae"], ["pasokoN", "yori", "migi"], ["pasokoN", "no", "hidari"]]
    assert out[3:] == CUT[3:]
    assert obj == ["pasokoN"] * 3 + ["terebi"] * 3


def test_words_said_in_every_category_are_not_joined():
    # 'no' follows 'terebi' in 2 of its 3 scenes, but it stands alone in both categories: free
    out, _, pairs = merge_split(CUT, CUT_OBJECTS, CATEGORIES, 2, exclude=CUT_LOCATION)
    assert ("terebi", "no") not in pairs and ("pasokoN", "no") not in pairs
    # a location word is never joined, even where only one category's scenes say it
    sentences = [["paso", "mae"], ["paso", "mae"], ["paso", "mae"], ["terebi", "migi"], ["terebi", "migi"],
                 ["terebi", "hidari"]]
    loc = ["mae", "mae", "mae", "migi", "migi", "hidari"]
    assert merge_split(sentences, CUT_OBJECTS, CATEGORIES, 2, exclude=loc)[2] == set()
    assert merge_split(sentences, CUT_OBJECTS, CATEGORIES, 2)[2] == {("paso", "mae"), ("terebi", "migi")}


def test_a_word_cut_in_three_is_joined_in_two_rounds():
    sentences = [["seN", "pu", "uki", "no", "mae"], ["seN", "pu", "uki", "yori", "migi"], ["seN", "pu", "uki", "no", "mae"],
                 ["terebi", "no", "mae"], ["terebi", "yori", "migi"], ["terebi", "no", "migi"]]
    objects = ["seN"] * 3 + ["terebi"] * 3
    out, obj, pairs = merge_split(sentences, objects, CATEGORIES, 2, exclude=["mae", "migi"])
    assert out[0] == ["seNpuuki", "no", "mae"] and obj[:3] == ["seNpuuki"] * 3
    assert merge_split(sentences, objects, CATEGORIES, 2, exclude=["mae", "migi"], rounds=1)[1][0] == "seNpu"
    assert pairs == {("seN", "pu"), ("seNpu", "uki")}


def test_the_docstring_examples_hold():
    import doctest

    import rescam.inference.glue as glue

    result = doctest.testmod(glue)
    assert result.attempted >= 2 and result.failed == 0


def test_pooled_scope_lends_one_lists_free_words_to_another():
    # pooled_corpus's steps on two lists of one corpus: list 0 glues 'no' onto every location word
    # it says with 'no', list 1 says 'no' alone in both concepts; only scope "lists" splits list 0
    from rescam.inference.iterative import _unglue_items

    def items():
        glued = {"sentences": [["terebi", "nomae"], ["tsukue", "nomae"], ["pasokoN", "yori", "mae"],
                               ["seNpuuki", "yori", "mae"], ["terebi", "nomigi"], ["tsukue", "yori", "migi"]],
                 "loc": ["nomae", "nomae", "mae", "mae", "nomigi", "migi"], "concepts": [0, 0, 0, 0, 1, 1]}
        apart = {"sentences": [["terebi", "no", "mae"], ["tsukue", "no", "migi"]], "loc": ["mae", "migi"],
                 "concepts": [0, 1]}
        return [glued, apart]

    alone = items()
    _unglue_items(alone, "loc", "concepts", 1, "list")
    assert alone == items()
    pooled = items()
    _unglue_items(pooled, "loc", "concepts", 1, "lists")
    assert pooled[0]["loc"] == ["mae", "mae", "mae", "mae", "migi", "migi"]
    assert pooled[0]["sentences"][0] == ["terebi", "no", "mae"] and pooled[1] == items()[1]
