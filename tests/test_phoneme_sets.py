"""Phoneme inventories as data (lexicon/data/*.toml) and the token-level helpers."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rescam.lexicon import phonemes as ph
from rescam.lexicon.phonemes import (
    BUILTIN_PHONEME_SETS, JULIUS_PHONEMES, PhonemeSet, load_phoneme_set, phoneme_edit_distance,
    phonemes_to_romaji, romaji_to_phonemes,
)

#: The inventory as it was hard-coded before it moved to data: it must not change.
OLD_JULIUS = ("a", "i", "u", "e", "o", "N", "q",
              "k", "g", "s", "z", "t", "d", "n", "h", "b", "p", "m", "r", "w", "y", "f", "j", "v",
              "sh", "ch", "ts", "ky", "gy", "ny", "hy", "my", "ry", "py", "by", "ty", "dy", "zy")


def test_japanese_set_is_the_julius_inventory():
    jp = load_phoneme_set("japanese")
    assert isinstance(jp, PhonemeSet)
    assert jp.phonemes == OLD_JULIUS == JULIUS_PHONEMES
    assert jp.vowels == ph.JULIUS_VOWELS == ("a", "i", "u", "e", "o")
    assert jp.special_morae == ph.JULIUS_SPECIAL_MORAE == ("N", "q")
    assert jp.separator == ""
    assert "doubled" in jp.description
    assert jp.tokenize("seNpuuki") == ("s", "e", "N", "p", "u", "u", "k", "i")
    assert jp.join(jp.tokenize("kyoqto")) == "kyoqto"


def test_english_cmu_set():
    en = load_phoneme_set("english_cmu")
    assert len(en.phonemes) == 40 and en.phonemes[-1] == "SIL" and en.silence == ("SIL",)
    assert {"AA", "AE", "AH", "ZH", "NG", "HH"} <= set(en.phonemes)
    assert set(en.vowels) <= set(en.phonemes) and en.special_morae == ()
    assert en.tokenize("G OW F AO R W ER D") == ("G", "OW", "F", "AO", "R", "W", "ER", "D")
    assert en.join(("T", "EH", "N")) == "T EH N"
    with pytest.raises(ValueError, match="'Q' is not a phoneme of 'english_cmu'"):
        en.tokenize("G Q")


def test_every_builtin_set_loads_and_is_frozen():
    for name in BUILTIN_PHONEME_SETS:
        s = load_phoneme_set(name)
        with pytest.raises(AttributeError):
            s.name = "x"


def test_load_from_path(tmp_path):
    f = tmp_path / "mini.toml"
    f.write_text('name = "mini"\nseparator = ""\nphonemes = ["a", "k", "ky"]\nvowels = ["a"]\n'
                 'special_morae = []\n')
    s = load_phoneme_set(f)
    assert s.tokenize("kyaka") == ("ky", "a", "k", "a")
    assert load_phoneme_set(str(f)) == s


@pytest.mark.parametrize("body,field", [
    ('phonemes = ["a", "k", "a"]\nvowels = ["a"]', "'phonemes' lists 'a' twice"),
    ('phonemes = []\nvowels = []', "'phonemes' is empty"),
    ('phonemes = ["a", "k"]\nvowels = ["a", "o"]', "'vowels' has 'o', which is not in 'phonemes'"),
    ('phonemes = ["a", "k"]\nvowels = ["a", "a"]', "'vowels' lists 'a' twice"),
    ('phonemes = ["a", ""]\nvowels = ["a"]', "'phonemes' has an empty"),
    ('phonemes = "ak"\nvowels = ["a"]', "'phonemes' must be a list"),
    ('vowels = ["a"]', "missing field 'phonemes'"),
    ('phonemes = ["a"]\nvowels = ["a"]\nvowel = ["a"]', "unknown field 'vowel'"),
    ('phonemes = ["a"]\nvowels = ["a"', "not valid TOML"),
])
def test_invalid_files_name_file_and_field(tmp_path, body, field):
    f = tmp_path / "bad.toml"
    special = "" if "special_morae" in body else 'special_morae = []\n'
    f.write_text(f'name = "bad"\nseparator = ""\n{special}{body}\n')
    with pytest.raises(ValueError) as info:
        load_phoneme_set(f)
    msg = str(info.value)
    assert msg.startswith(f"{f}: ") and field in msg


def test_unknown_builtin_name():
    with pytest.raises(ValueError, match="unknown phoneme set 'klingon'.*japanese"):
        load_phoneme_set("klingon")


WORDS = ["seNpuuki", "ushiro", "tsukue", "kyoqto", "mae", "hidari", "terebi", "sukuriiN", "pasokoN",
         "chaawaN", "jiyuu", "ryokaN", "shiNbuN"]


@pytest.mark.parametrize("word", WORDS)
def test_phonemes_to_romaji_round_trip(word):
    tokens = romaji_to_phonemes(word)
    assert phonemes_to_romaji(tokens) == word
    assert romaji_to_phonemes(phonemes_to_romaji(tokens)) == tokens


@settings(max_examples=100, deadline=None)
@given(st.lists(st.sampled_from(JULIUS_PHONEMES), max_size=12).map("".join))
def test_round_trip_for_any_romaji_word(word):
    assert phonemes_to_romaji(romaji_to_phonemes(word)) == word


def test_phonemes_to_romaji_rejects_ambiguous_and_unknown_tokens():
    with pytest.raises(ValueError, match="ambiguous"):
        phonemes_to_romaji(("s", "h", "i"))
    with pytest.raises(ValueError, match="token 1"):
        phonemes_to_romaji(("a", "x"))
    assert phonemes_to_romaji(("s", "h", "i"), strict=False) == "shi"


def test_phoneme_edit_distance_counts_tokens():
    assert phoneme_edit_distance(romaji_to_phonemes("seNpuki"), romaji_to_phonemes("seNpuuki")) == 1
    assert phoneme_edit_distance(("sh", "i"), ("s", "i")) == 1      # one token, not two letters
    assert phoneme_edit_distance((), ("a", "b")) == 2
    assert phoneme_edit_distance(["G", "OW"], ("G", "OW")) == 0
    with pytest.raises(TypeError, match="sequence of phoneme tokens"):
        phoneme_edit_distance("shi", ("s", "i"))
