"""Simulated phoneme recognizer (rescam.lexicon.recognizer): error rate, lattice shape, seeds, errors."""

import math

import numpy as np
import pytest

from rescam.config import load_config
from rescam.lexicon.lattice import EPS
from rescam.lexicon.phonemes import JULIUS_PHONEMES
from rescam.lexicon.recognizer import (DEFAULT_CONFUSION, SimulatedRecognizer, corpus_phonemes, load_confusion,
                                       one_best, phoneme_error_rate)
from rescam.scenes import simulate_experiment1


@pytest.fixture(scope="module")
def corpus():
    """The 76 utterances of Experiment I (Sec. 5.1), as true phoneme sequences."""
    return corpus_phonemes(simulate_experiment1(3, seed=0))


# ---------------------------------------------------------------------- confusion data
def test_shipped_confusion_is_a_distribution_per_row():
    conf = load_confusion()
    assert conf.phonemes == JULIUS_PHONEMES
    np.testing.assert_allclose(conf.substitution.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(np.diag(conf.substitution) == 0)
    assert conf.insertion.sum() == pytest.approx(1.0)
    i = conf.index
    for a, b in [("k", "g"), ("t", "d"), ("s", "z"), ("p", "b"), ("h", "f"), ("m", "n"), ("i", "e"),
                 ("u", "o"), ("r", "d"), ("sh", "ch"), ("ts", "ch")]:
        assert conf.substitution[i[a], i[b]] >= 0.2, (a, b)     # the confusable groups dominate


@pytest.mark.parametrize("text,match", [
    ('format = "x"\n[insertion]\na = 1.0\n', r"missing table \[substitution\]"),
    ('[substitution]\na = { o = 0.5 }\n[insertion]\na = 1.0\n', r"substitution\.a: probabilities sum to 0\.5"),
    ('[substitution]\nxx = { o = 1.0 }\n[insertion]\na = 1.0\n', r"substitution\.xx: unknown phoneme"),
    ('[substitution]\na = { a = 1.0 }\n[insertion]\na = 1.0\n', r"substitution\.a\.a: .*itself"),
    ('[substitution]\na = { o = -1.0, e = 2.0 }\n[insertion]\na = 1.0\n', r"substitution\.a\.o: must be"),
    ('[substitution]\na = { o = 1.0 }\n[insertion]\na = 1.0\n', r"substitution: no row for phoneme 'i'"),
    ('[substitution\n', "invalid TOML"),
])
def test_bad_confusion_files_name_file_and_field(tmp_path, text, match):
    path = tmp_path / "conf.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as err:
        load_confusion(path)
    assert str(path) in str(err.value)


def test_default_confusion_path_exists():
    assert DEFAULT_CONFUSION.is_file()


# ---------------------------------------------------------------------- error rate
def _ops_sd(rec: SimulatedRecognizer, n: int) -> float:
    """sd of (S + D + I) / N: a sum of N Bernoulli draws for S-or-D plus N for I."""
    p_sd, p_i = rec.p_sub + rec.p_del, rec.p_ins
    return math.sqrt((p_sd * (1 - p_sd) + p_i * (1 - p_i)) / n)


@pytest.mark.parametrize("per", [0.1, 0.2, 0.3])
def test_one_best_per_matches_the_configured_rate(corpus, per):
    """Over the 1122 phonemes of the corpus the error count is binomial-like: sd ~ 0.009-0.015.
    Tolerance: 4 sd for the drawn (S+D+I)/N; the Levenshtein PER of the 1-best can only be lower
    (a deletion next to an insertion aligns as one substitution), by about 2 p_del p_ins <= 0.01."""
    names, utts = corpus
    rec = SimulatedRecognizer(per=per)
    sims = rec.simulate_corpus(utts, names, seed=0)
    n = sum(map(len, utts))
    sd = _ops_sd(rec, n)
    drawn = sum(s.n_errors for s in sims) / n
    assert abs(drawn - per) < 4 * sd
    hyps = [one_best(s.lattice) for s in sims]
    assert hyps == [s.hypothesis for s in sims]          # the lattice's 1-best is the erroneous hypothesis
    measured = phoneme_error_rate(hyps, utts)
    assert measured <= drawn + 1e-12
    assert abs(measured - per) < 4 * sd + 0.01


def test_per_zero_gives_the_truth(corpus):
    names, utts = corpus
    lats = SimulatedRecognizer(per=0.0).recognize_corpus(utts, names, seed=3)
    assert [one_best(lat) for lat in lats] == [tuple(u) for u in utts]


def test_density_one_is_a_single_path(corpus):
    names, utts = corpus
    for lat in SimulatedRecognizer(per=0.3, density=1.0).recognize_corpus(utts[:20], names[:20], seed=1):
        assert lat.n_arcs == lat.n_nodes - 1
        assert len(lat.nbest(3, unique=False)) == 1


@pytest.mark.parametrize("density", [1.5, 2.5])
def test_density_is_the_mean_arcs_per_slot(corpus, density):
    names, utts = corpus
    lats = SimulatedRecognizer(per=0.2, density=density).recognize_corpus(utts, names, seed=0)
    arcs = sum(lat.n_arcs for lat in lats)
    slots = sum(lat.n_nodes - 1 for lat in lats)
    # deletion slots exist only when they got a competitor, so they push the mean up slightly
    assert abs(arcs / slots - density) < 0.1


def test_sausage_best_arc_wins_each_slot(corpus):
    names, utts = corpus
    rec = SimulatedRecognizer(per=0.3, density=2.0, min_margin=0.1)
    for lat in rec.recognize_corpus(utts[:10], names[:10], seed=2):
        assert np.all(lat.dst == lat.src + 1)                   # a confusion network
        for v in range(lat.n_nodes - 1):
            ac = np.sort(lat.ac[lat.src == v])[::-1]
            if ac.size > 1:
                assert ac[0] - ac[1] >= 0.1 - 1e-12
        assert len(set(lat.labels) - set(JULIUS_PHONEMES) - {EPS}) == 0


def test_true_phoneme_is_often_a_competitor(corpus):
    """Substitutions only (slots align with the truth), 2 competitors on average, always offering
    the truth first: the truth is in a substituted slot iff the slot got >= 1 competitor."""
    names, utts = corpus
    rec = SimulatedRecognizer(per=0.5, density=3.0, insertion_share=0.0, deletion_share=0.0,
                              correct_in_competitors=1.0)
    hit = total = 0
    for sim in rec.simulate_corpus(utts, names, seed=0):
        lat = sim.lattice
        assert lat.n_nodes - 1 == len(sim.truth)
        for i, p in enumerate(sim.truth):
            if sim.hypothesis[i] != p:
                total += 1
                hit += p in {lat.labels[a] for a in np.flatnonzero(lat.src == i)}
    assert hit / total == pytest.approx(1 - math.exp(-2.0), abs=0.05)


# ---------------------------------------------------------------------- seeds
def _same(a, b) -> bool:
    # Lattice's dataclass == compares numpy arrays elementwise and raises, so compare fields
    return (a.n_nodes == b.n_nodes and a.labels == b.labels and np.array_equal(a.src, b.src)
            and np.array_equal(a.dst, b.dst) and np.array_equal(a.ac, b.ac))


def test_same_seed_same_lattice_and_independent_streams(corpus):
    names, utts = corpus
    rec = SimulatedRecognizer()
    a = rec.lattice(utts[0], seed=5, name="x")
    b = rec.lattice(utts[0], seed=5, name="x")
    assert _same(a, b)
    assert not _same(a, rec.lattice(utts[0], seed=6, name="x"))
    first = rec.recognize_corpus(utts[:5], names[:5], seed=9)
    more = rec.recognize_corpus(utts[:8], names[:8], seed=9)
    for x, y in zip(first, more):                    # spawned streams: appending leaves others alone
        assert _same(x, y)
    assert [lat.name for lat in first] == names[:5]


# ---------------------------------------------------------------------- errors
def test_errors_name_the_utterance_and_field():
    rec = SimulatedRecognizer()
    with pytest.raises(ValueError, match=r"s007: unknown phoneme 'x'"):
        rec.lattice(("k", "x"), seed=0, name="s007")
    with pytest.raises(ValueError, match=r"s008: empty utterance"):
        rec.lattice((), seed=0, name="s008")
    for bad in (-0.1, 1.0, 1.5):
        with pytest.raises(ValueError, match=r"^per must be"):
            SimulatedRecognizer(per=bad)
    with pytest.raises(ValueError, match="density"):
        SimulatedRecognizer(density=0.5)
    with pytest.raises(ValueError, match="insertion_share"):
        SimulatedRecognizer(insertion_share=0.7, deletion_share=0.7)
    with pytest.raises(ValueError, match="names"):
        rec.recognize_corpus([("a",)], names=["a", "b"])


def test_from_config_and_config_validation():
    from rescam.config import ConfigError

    cfg = load_config()
    rec = SimulatedRecognizer.from_config(cfg.recognizer)
    assert (rec.per, rec.density) == (0.2, 1.5)
    for bad in (-0.01, 1.0):
        with pytest.raises(ConfigError, match=r"recognizer\.per"):
            load_config(overrides={"recognizer.per": bad})
