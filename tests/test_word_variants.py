"""experiments/word_variants.py's tally of one true word's location words over the K lists
(hand-made records; the fits that produce them are run_algorithm1's, tested elsewhere)."""

import importlib.util
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "word_variants.py"
_spec = importlib.util.spec_from_file_location("word_variants", _PATH)
word_variants = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(word_variants)


def test_tally_counts_commonest_lists_most_scenes_and_selections():
    records = [
        (1, 0, False, [("hidari", 9), ("hi", 2)]),
        (1, 1, True, [("hi", 13), ("hidari", 1)]),
        (2, 0, True, [("dari", 12), ("hi", 3)]),
        (2, 1, False, [("hi", 4), ("dari", 4)]),
    ]
    assert word_variants.tally(records) == [("hi", 2, 13, 1), ("hidari", 1, 9, 0), ("dari", 1, 12, 1)]
