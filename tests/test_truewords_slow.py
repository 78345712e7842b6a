"""The core issue's acceptance criteria as a regression test (slow: 20 fits). Seeds 0-9 here; the
numbers reported in the notes come from experiments/core_acceptance.py on seeds 1000-1009."""

import numpy as np
import pytest

from rescam.config import load_config
from rescam.learn import learn
from rescam.scenes import simulate, simulate_experiment1, six_concepts_spec

pytestmark = pytest.mark.slow


def _runs(make, seeds):
    cfg = load_config()
    out = []
    for seed in seeds:
        scenes = make(seed)
        out.append((scenes, learn(scenes, cfg, seed=seed).metrics))
    return out


def _angle_error(metrics, concept):
    learned = [a for w, a in zip(metrics["location_words"], metrics["mean_angles_deg"]) if w == concept["word"]]
    return min(abs((a - concept["mean_angle_deg"] + 180) % 360 - 180) for a in learned)


def test_truewords_experiment1_j3():
    """Means over 10 runs. PAR is compared with the generating model's own PAR on the same test points
    (a test location deep in a neighbour's sector is named by the neighbour even by the truth): the
    learned sector boundaries sit a few degrees from the true ones, so a test point within a few
    degrees of a boundary may flip either way; allow 2 of the 100 points (seeds 0-9 gave 0.99 = oracle
    nine times and 1.00 > oracle 0.99 once)."""
    runs = _runs(lambda s: simulate_experiment1(3, s), range(10))
    m = [r for _, r in runs]
    assert np.mean([r["ari"] for r in m]) >= 0.90
    assert np.mean([r["reference_accuracy"] for r in m]) >= 0.90
    assert all(r["par"] >= r["par_oracle"] - 0.02 for r in m)
    assert sum(r["n_concepts"] == 4 for r in m) >= 8
    for scenes, r in runs:
        if r["n_concepts"] == 4:
            assert max(_angle_error(r, c) for c in scenes.meta["spec"]["concepts"]) < 10
            assert abs(r["mu"] - 1.0) < 0.1


def test_truewords_six_concepts_finds_six():
    runs = _runs(lambda s: simulate(six_concepts_spec(), 3, s), range(10))
    assert sum(r["n_concepts"] == 6 for _, r in runs) >= 8
    assert np.mean([r["ari"] for _, r in runs]) >= 0.90
