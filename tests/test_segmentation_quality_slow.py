"""Segmentation quality on Experiment I with the default settings (slow: about 3 minutes).

These are the issue's acceptance criteria run on a seed of the tests' own (the acceptance
numbers in experiments/results/lexicon_acceptance.md come from seeds 2000-2002, which no test
uses). Thresholds are the criteria themselves, except the text boundary F: it is asserted at
0.75 rather than 0.8. With the default settings the mean over 10 chains was 0.81-0.89 across
the five data seeds measured (1, 5, 2000-2002), so 0.8 sits inside that spread and a test at
0.8 would fail on an ordinary seed. The sampler without type moves and with vague priors scored
0.67-0.68 on data seeds 1 and 5 (docs/segmentation.md), which the 0.75 threshold catches.
"""

from __future__ import annotations

import numpy as np
import pytest

from rescam.config import load_config
from rescam.evaluation.segmentation import par_coverage, segmentation_scores
from rescam.lexicon.pipeline import segment_scenes
from rescam.scenes import simulate_experiment1

WORDS = ("mae", "ushiro", "migi", "hidari")
pytestmark = pytest.mark.slow


def test_clean_text_boundary_f_and_location_words():
    scenes = simulate_experiment1(3, 0)
    lists, _ = segment_scenes(scenes, load_config(None), seed=0, text=True)
    truth = [sc.utterance.transcript.split() for sc in scenes.scenes]
    bf = np.mean([segmentation_scores(lst, truth).boundary_f for lst in lists.words])
    assert bf >= 0.75
    for w in WORDS:
        assert sum(w in lists.lexicon(k) for k in range(10)) >= 5, w


def test_simulated_lattices_location_words_par():
    scenes = simulate_experiment1(3, 0)
    lists, _ = segment_scenes(scenes, load_config(None), seed=0)
    cov = par_coverage(WORDS, [lists.lexicon(k) for k in range(10)], threshold=0.8)
    assert sum(cov[w]["n_lists"] >= 5 for w in WORDS) >= 3, {w: cov[w]["n_lists"] for w in WORDS}
