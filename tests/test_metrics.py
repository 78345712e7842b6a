import numpy as np
import pytest

from rescam.evaluation.figures import plot_data, plot_distributions, to_xy
from rescam.evaluation.metrics import (
    TrueConcept, adjusted_rand, as_true_concept, kappa_from_resultant, metrics_dict,
    n_concepts, par_location_words, reference_accuracy, true_concepts_from_truth,
)
from rescam.inference.estimate import PointEstimate

VOCAB = ("mae", "ushiro", "migi", "hidari", "kokowa")
TABLE4 = [("mae", 0.0, 14.0), ("ushiro", np.pi / 2, 14.0), ("migi", np.pi, 14.0),
          ("hidari", 3 * np.pi / 2, 14.0)]


def _estimate(words=(0, 1, 2, 3), N=40):
    phi = np.full((4, len(VOCAB)), 0.01)
    for s, w in enumerate(words):
        phi[s, w] = 1 - 0.01 * (len(VOCAB) - 1)
    part = np.repeat(np.arange(4), N // 4)
    return PointEstimate(partition=part, reference=np.zeros(N, int), weights=np.full(4, .25),
                         mu=1.0, lam=25.0, nu=np.array([0.0, np.pi / 2, np.pi, 3 * np.pi / 2]),
                         kappa=np.full(4, 14.0), phi=phi, psi=np.full(len(VOCAB), 0.2),
                         vocab=VOCAB)


def _data(N=200, J=3, seed=0):
    rng = np.random.default_rng(seed)
    conc = rng.integers(0, 4, N)
    ref = rng.integers(0, J, N)
    dist = rng.uniform(0.1, 5.0, (N, J))
    ang = rng.uniform(0, 2 * np.pi, (N, J))
    dist[np.arange(N), ref] = rng.normal(1.0, 0.2, N)
    ang[np.arange(N), ref] = np.mod(rng.vonmises(np.array([t[1] for t in TABLE4])[conc], 14.0),
                                    2 * np.pi)
    mask = np.ones((N, J), bool)
    words = tuple(TABLE4[c][0] for c in conc)
    return dist, ang, mask, conc, ref, words


def test_ari_and_reference_accuracy_ignore_missing_truth():
    assert adjusted_rand([0, 0, 1, 1, -1], [5, 5, 2, 2, 0]) == 1.0
    assert reference_accuracy([0, 1, 2, -1], [0, 1, 0, 2]) == pytest.approx(2 / 3)
    with pytest.raises(ValueError):
        adjusted_rand([-1, -1], [0, 1])


def test_par_perfect_and_wrong_word():
    res = par_location_words(_estimate(), TABLE4, seed=1)
    assert res["par"] == 1.0
    assert set(res["par_by_word"]) == {"mae", "ushiro", "migi", "hidari"}
    assert all(len(v) == 25 for v in res["chosen_words"].values())
    # concept 'migi' learned the word 'mae': 1 - lev(mae, migi)/4 = 1 - 3/4
    res = par_location_words(_estimate(words=(0, 1, 0, 3)), TABLE4, seed=1)
    assert res["par_by_word"]["migi"] == pytest.approx(0.25)
    assert res["par"] == pytest.approx((3 + 0.25) / 4)


def test_as_true_concept_variants():
    class Spec:
        word, mean_angle_rad, kappa = "mae", 0.0, 14.0
    assert as_true_concept(Spec()) == TrueConcept("mae", 0.0, 14.0)
    assert as_true_concept({"word": "migi", "nu": 3.1, "kappa": 2}).word == "migi"
    assert as_true_concept(("mae", 0.0, 14.0, 1.0, 0.2)).distance_sd == 0.2


def test_true_concepts_from_truth_recovers_table4():
    dist, ang, mask, conc, ref, words = _data(N=800)
    specs = true_concepts_from_truth(ang, dist, mask, conc, ref, words)
    assert [s.word for s in specs] == ["mae", "ushiro", "migi", "hidari"]
    for s, (_, nu, kappa) in zip(specs, TABLE4):
        assert abs(np.angle(np.exp(1j * (s.mean_angle - nu)))) < 0.1
        assert 10 < s.kappa < 19
        assert s.distance_mean == pytest.approx(1.0, abs=0.05)
        assert s.distance_sd == pytest.approx(0.2, abs=0.05)
    assert kappa_from_resultant(0.0) == 0.0


def test_metrics_dict_without_and_with_truth():
    est = _estimate()
    m = metrics_dict(est)
    assert m == {"n_concepts": 4, "location_words": ["mae", "ushiro", "migi", "hidari"]}
    for key in ("ari", "par", "reference_accuracy", "par_by_word"):
        assert key not in m
    m = metrics_dict(est, true_concept=est.partition, true_reference=est.reference,
                     true_concepts=TABLE4)
    assert m["ari"] == 1.0 and m["reference_accuracy"] == 1.0
    assert m["par"] > 0.95                        # a tail test point may cross a boundary
    assert n_concepts(est) == 4 and set(m["par_by_word"]) == {t[0] for t in TABLE4}


def test_reference_frame():
    x, y = to_xy(np.array([1.0, 1.0]), np.array([0.0, np.pi / 2]))
    np.testing.assert_allclose([x[0], y[0]], [0, 1], atol=1e-12)   # front: towards the robot
    np.testing.assert_allclose([x[1], y[1]], [-1, 0], atol=1e-12)  # 90 deg counter-clockwise


def test_figures_written(tmp_path):
    p = plot_distributions(TABLE4, _estimate(), tmp_path / "fig8.png")
    assert p.exists() and p.stat().st_size > 1000
    p = plot_distributions(None, _estimate(), tmp_path / "est_only.png")
    assert p.exists() and p.stat().st_size > 1000
    dist, ang, mask, conc, ref, _ = _data()
    p = plot_data(dist, ang, mask, conc, ref, tmp_path / "fig7.png",
                  vocab_by_concept=[t[0] for t in TABLE4])
    assert p.exists() and p.stat().st_size > 1000
    p = plot_data(dist, ang, None, None, None, tmp_path / "nogt.png")
    assert p.exists() and p.stat().st_size > 1000
