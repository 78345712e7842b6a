import pytest

from rescam.lexicon.phonemes import JULIUS_PHONEMES, phoneme_accuracy, romaji_to_phonemes


def test_inventory_has_core_tokens():
    for t in ("a", "i", "u", "e", "o", "N", "q", "sh", "ch", "ts", "j", "ky", "ry", "f", "w", "y"):
        assert t in JULIUS_PHONEMES


def test_greedy_longest_match_and_long_vowels():
    assert romaji_to_phonemes("seNpuuki") == ("s", "e", "N", "p", "u", "u", "k", "i")
    assert romaji_to_phonemes("ushiro") == ("u", "sh", "i", "r", "o")
    assert romaji_to_phonemes("tsukue") == ("ts", "u", "k", "u", "e")
    assert romaji_to_phonemes("kyoqto") == ("ky", "o", "q", "t", "o")


@pytest.mark.parametrize("est,correct,par", [
    ("mae", "mae", 1.0), ("ushiro", "ushiro", 1.0), ("migi", "migi", 1.0),
    ("hidari", "hidari", 1.0), ("terebi", "terebi", 1.0), ("tsukue", "tsukue", 1.0),
    ("seNpuki", "seNpuuki", 0.875), ("sukuri", "sukuriiN", 0.75),
    ("pasoko", "pasokoN", 1 - 1 / 7),
])
def test_table12_par(est, correct, par):
    assert phoneme_accuracy(est, correct) == pytest.approx(par)
    assert round(phoneme_accuracy(est, correct), 2) == round(par, 2)


def test_par_floor_zero_and_empty_estimate():
    assert phoneme_accuracy("kokononamaewa", "mae") == 0.0
    assert phoneme_accuracy("", "mae") == 0.0


def test_unknown_letter_names_word():
    with pytest.raises(ValueError, match="x-ray"):
        romaji_to_phonemes("x-ray")


def test_custom_inventory():
    inv = ("th", "t", "h", "e", "r")
    assert romaji_to_phonemes("there", inventory=inv) == ("th", "e", "r", "e")
    assert phoneme_accuracy("thee", "there", inventory=inv) == pytest.approx(0.75)
