"""experiments/whole_words.py: the counts behind its table, on hand-made lists and lattices
(the segmentation run itself is the script's; here only what it counts)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import SimpleNamespace

import pytest

from rescam.lexicon.phonemes import romaji_to_phonemes
from rescam.scenes.schema import SceneSet

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "whole_words.py"
_spec = importlib.util.spec_from_file_location("whole_words", _PATH)
whole_words = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(whole_words)


def test_whole_rate_counts_tokens_per_list_and_glue_counts_function_word_prefixes():
    truth = [["terebi", "no", "mae"], ["kokowa", "hidari"], ["tsukue", "yori", "mae", "dane"]]
    lists = SimpleNamespace(words=[
        [["terebi", "no", "mae"], ["kokowa", "hi", "dari"], ["tsukue", "yorimae", "dane"]],
        [["tere", "bi", "nomae"], ["kokowa", "hidari"], ["tsukue", "yori", "mae", "dane"]],
    ])
    rates = whole_words.whole_rates(lists, truth, ("mae", "hidari", "terebi"))
    assert rates == {"mae": 0.5, "hidari": 0.5, "terebi": 0.5}      # mae: 1 of 2 in each list
    # glued: 'yorimae' (list 0, scene 2) and 'nomae' (list 1, scene 0); 'mae' alone is not glue
    assert whole_words.glue_rate(lists, 3) == pytest.approx((1 / 3 + 1 / 3) / 2)


def test_one_best_rate_asks_for_the_phonemes_anywhere_in_the_best_path(monkeypatch):
    scenes = SceneSet.model_validate({"format": "rescam-scenes/1", "scenes": [
        {"candidates": [{"distance": 1.0, "angle": 0.0}], "utterance": {"transcript": t}}
        for t in ("terebi no mae", "kokowa hidari", "mae dane")]})
    best = {"a": "t e r e b i n o m a e", "b": "k o k o w a f i d a r i", "c": "m a e d a n e"}
    monkeypatch.setattr(whole_words, "one_best", lambda lat: tuple(best[lat].split()))
    rates = whole_words.one_best_rates(scenes, ["a", "b", "c"], ("mae", "hidari", "terebi"))
    assert rates == {"mae": (2, 2), "hidari": (0, 1), "terebi": (1, 1)}
    assert " ".join(romaji_to_phonemes("hidari")) == "h i d a r i"        # what 'fidari' misses
