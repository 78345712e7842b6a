"""experiments/object_word_cuts.py: how a scene's word sequence spells its true object word."""

from __future__ import annotations

import importlib.util
from collections import Counter
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "object_word_cuts.py"
_spec = importlib.util.spec_from_file_location("object_word_cuts", _PATH)
object_word_cuts = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(object_word_cuts)


def test_start_of_takes_the_first_two_syllables():
    assert object_word_cuts.start_of("pasokoN") == "paso"
    assert object_word_cuts.start_of("seNpuuki") == "seN"      # 'se' + the mora 'N'
    assert object_word_cuts.start_of("sukuriiN", 3) == "sukuri"


def test_spellings_counts_whole_cut_and_lost_starts():
    said = [["kokowa", "pasokoN", "no", "migi", "dayo"]] * 4 + [["terebi", "yori", "mae"]]
    sentences = [["kokowa", "pasokoN", "no", "migi", "dayo"],
                 ["kokowa", "paso", "kono", "migi", "dayo"],
                 ["koko", "wapaso", "koN", "nomigi"],          # the start glued to the carrier: lost
                 ["paso"],
                 ["terebi", "yori", "mae"]]
    n, whole, pairs = object_word_cuts.spellings(sentences, said, "pasokoN")
    assert (n, whole) == (4, 1)                    # the 'terebi' scene does not say it
    assert pairs == Counter({"paso | kono": 1, "(no token starts with 'paso')": 1, "paso | </s>": 1})
    with pytest.raises(ValueError, match="no object words"):
        object_word_cuts.run_cell(str(Path(__file__).resolve().parents[1] / "configs" / "experiment1.toml"), "", 0)
