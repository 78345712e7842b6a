"""Segmentation quality on Experiment I with the default settings (slow: about 3 minutes).

These are the issue's acceptance criteria run on a seed of the tests' own (the acceptance
numbers in experiments/results/lexicon_acceptance.md come from seeds 2000-2002, which no test
uses). Thresholds are the criteria themselves, except the text boundary F: it is asserted at
0.75 rather than 0.8, because on one seed the mean over 10 chains varies by about +-0.04
between sampler seeds (measured on data seeds 1 and 5: 0.86 and 0.89 with sampler seed 1), and
a test must not fail on a sampler seed that happens to be unlucky. A sampler that lost its
length prior or its type moves falls to about 0.67, below the threshold.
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
