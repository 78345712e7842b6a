"""The Lattice type against brute-force enumeration of all paths on small random DAGs."""

from collections import defaultdict

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rescam.lexicon.lattice import EPS, Lattice, LatticeError, logaddexp

SETTINGS = settings(max_examples=100, deadline=None)


@st.composite
def dags(draw, max_nodes=6, eps=True, grid=False):
    """A random DAG lattice: a backbone path 0 -> ... -> n-1 plus random forward arcs, with node
    ids shuffled so that topological order is not the numbering."""
    n = draw(st.integers(2, max_nodes))
    pairs = [(i, i + 1) for i in range(n - 1)]
    extra = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=8))
    pairs += [(min(a, b), max(a, b)) for a, b in extra if a != b]
    alphabet = ["a", "b", "c"] + ([EPS] if eps else [])
    labels = draw(st.lists(st.sampled_from(alphabet), min_size=len(pairs), max_size=len(pairs)))
    # grid: quarter steps, so that sums are exact and ties with a beam are real ties
    score = st.integers(-20, 2).map(lambda k: k / 4) if grid else st.floats(-5, 0.5, allow_nan=False)
    ac = draw(st.lists(score, min_size=len(pairs), max_size=len(pairs)))
    lm = draw(st.lists(score, min_size=len(pairs), max_size=len(pairs)))
    perm = draw(st.permutations(range(n)))
    return Lattice(n_nodes=n, src=[perm[a] for a, _ in pairs], dst=[perm[b] for _, b in pairs],
                   labels=labels, ac=ac, lm=lm, start=perm[0], end=perm[n - 1])


def all_paths(lat):
    """Every start -> end path as a list of arc ids (exponential; small lattices only)."""
    out = lat.out_arcs()
    paths = []

    def walk(v, arcs):
        if v == lat.end:
            paths.append(list(arcs))
        for a in out[v]:
            walk(int(lat.dst[a]), arcs + [a])
    walk(lat.start, [])
    return paths


def path_score(lat, arcs, acs=1.0, lms=1.0):
    return float(sum(acs * lat.ac[a] + lms * lat.lm[a] for a in arcs))


def sequence_distribution(lat):
    """log-sum of path scores per label sequence (epsilons dropped)."""
    acc = defaultdict(list)
    for p in all_paths(lat):
        acc[tuple(lat.labels[a] for a in p if lat.labels[a] != EPS)].append(path_score(lat, p))
    return {k: float(np.logaddexp.reduce(v)) for k, v in acc.items()}


@SETTINGS
@given(dags(), st.floats(0.1, 2.0), st.floats(0.0, 2.0))
def test_log_total_is_logsumexp_of_all_paths(lat, acs, lms):
    scores = [path_score(lat, p, acs, lms) for p in all_paths(lat)]
    assert lat.log_total(acs, lms) == pytest.approx(float(np.logaddexp.reduce(scores)), abs=1e-9)


@SETTINGS
@given(dags())
def test_arc_posteriors_match_enumeration(lat):
    paths = all_paths(lat)
    scores = np.array([path_score(lat, p) for p in paths])
    probs = np.exp(scores - np.logaddexp.reduce(scores))
    expected = np.zeros(lat.n_arcs)
    for p, pr in zip(paths, probs):
        for a in p:
            expected[a] += pr
    np.testing.assert_allclose(lat.arc_posteriors(), expected, atol=1e-9)


@SETTINGS
@given(dags(), st.integers(1, 12))
def test_nbest_matches_brute_force(lat, n):
    best = {}
    for p in all_paths(lat):
        labels = tuple(lat.labels[a] for a in p if lat.labels[a] != EPS)
        best[labels] = max(best.get(labels, -np.inf), path_score(lat, p))
    expected = sorted(best.values(), reverse=True)[:n]
    got = lat.nbest(n)
    assert [s for _, s in got] == pytest.approx(expected, abs=1e-9)
    for labels, s in got:                 # each reported score is that sequence's best path
        assert best[labels] == pytest.approx(s, abs=1e-9)


@SETTINGS
@given(dags(), st.integers(1, 12))
def test_nbest_non_unique_lists_paths(lat, n):
    scores = sorted((path_score(lat, p) for p in all_paths(lat)), reverse=True)[:n]
    got = lat.nbest(n, unique=False)
    assert [s for _, s in got] == pytest.approx(scores, abs=1e-9)


@SETTINGS
@given(dags())
def test_remove_epsilons_preserves_sequence_distribution(lat):
    want = sequence_distribution(lat)
    want.pop((), None)                  # the empty sequence has no epsilon-free path
    if not want:
        with pytest.raises(LatticeError, match="empty sequence"):
            lat.remove_epsilons()
        return
    out = lat.remove_epsilons()
    assert EPS not in out.labels
    got = sequence_distribution(out)
    assert set(got) == set(want)
    for k in want:
        assert got[k] == pytest.approx(want[k], abs=1e-9)


def _arc_keys(lat, arcs):
    return sorted((lat.labels[a], round(float(lat.ac[a]), 9), round(float(lat.lm[a]), 9)) for a in arcs)


@SETTINGS
@given(dags(), st.floats(0.0, 1.0))
def test_prune_min_posterior_keeps_the_arcs_of_likely_paths(lat, frac):
    post = lat.arc_posteriors()
    # a threshold at or below the weakest arc of some path leaves that path in
    viterbi = max(all_paths(lat), key=lambda p: path_score(lat, p))
    threshold = frac * min((post[a] for a in viterbi), default=1.0)
    pruned = lat.prune(min_posterior=threshold)
    # brute force: the arcs of the paths whose every arc is at or above the threshold
    keep = {a for p in all_paths(lat) if all(post[a] >= threshold for a in p) for a in p}
    assert _arc_keys(pruned, range(pruned.n_arcs)) == _arc_keys(lat, keep)
    assert pruned.nbest(1)[0][1] == pytest.approx(lat.nbest(1)[0][1])


@SETTINGS
@given(dags(grid=True), st.integers(0, 12).map(lambda k: k / 4))
def test_prune_beam_keeps_arcs_whose_best_path_is_within_the_beam(lat, beam):
    pruned = lat.prune(beam=beam)
    paths = all_paths(lat)
    best = max(path_score(lat, p) for p in paths)
    # brute force: an arc stays when the best path through it is within the beam
    through = {a: max(path_score(lat, p) for p in paths if a in p) for p in paths for a in p}
    keep = [a for a, sc in through.items() if sc >= best - beam - 1e-9]
    assert _arc_keys(pruned, range(pruned.n_arcs)) == _arc_keys(lat, keep)
    assert pruned.nbest(1)[0][1] == pytest.approx(best)


def test_linear_and_simple_lattice():
    lat = Lattice.linear(["m", "a", "e"], ac=[-1.0, -2.0, -0.5])
    assert lat.nbest(3) == [(("m", "a", "e"), -3.5)]
    assert lat.log_total() == pytest.approx(-3.5)
    np.testing.assert_allclose(lat.arc_posteriors(), 1.0)


def _lat(**kw):
    base = dict(n_nodes=3, src=[0, 1], dst=[1, 2], labels=["a", "b"], ac=[0.0, 0.0], name="utt7")
    base.update(kw)
    return Lattice(**base)


@pytest.mark.parametrize("kw,match", [
    (dict(src=[0, 1, 2], dst=[1, 2, 1], labels=["a", "b", "c"], ac=[0, 0, 0]), "cycle"),
    (dict(ac=[0.0, float("nan")]), "field 'ac'"),
    (dict(lm=[float("inf"), 0.0]), "field 'lm'"),
    (dict(src=[0], dst=[1], labels=["a"], ac=[0.0]), "no path"),
    (dict(dst=[1, 3]), "field 'dst' = 3"),
    (dict(src=[-1, 1]), "field 'src' = -1"),
    (dict(end=5), "field 'end'"),
    (dict(start=-1), "field 'start'"),
    (dict(ac=[0.0]), "field 'ac' has 1 entries"),
    (dict(n_nodes=0, src=[], dst=[], labels=[], ac=[]), "n_nodes"),
    (dict(times=[0.0, 1.0]), "field 'times'"),
])
def test_constructor_errors_name_lattice_and_field(kw, match):
    with pytest.raises(LatticeError, match=match) as info:
        _lat(**kw)
    assert str(info.value).startswith("utt7: ")
    assert "\n" not in str(info.value)


def test_linear_rejects_empty():
    with pytest.raises(LatticeError, match="empty"):
        Lattice.linear([])


def test_nbest_rejects_bad_n():
    with pytest.raises(ValueError):
        _lat().nbest(0)


def test_scalar_logaddexp_is_numpys_bit_for_bit():
    """The lattice loops log-add Python floats with ``logaddexp``; it must give NumPy's double
    exactly, or the segments' scores (and every draw downstream) would move in the last bits."""
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(-50, 40, 20000), rng.normal(0, 1, 20000), [-np.inf, -np.inf, 0.0, 3.0]])
    y = np.concatenate([x[:20000] + rng.normal(0, 5, 20000), x[20000:40000] * (1 + 1e-12), [-np.inf, 1.0, 0.0, -np.inf]])
    got = np.array([logaddexp(a, b) for a, b in zip(x.tolist(), y.tolist())])
    want = np.logaddexp(x, y)
    assert np.array_equal(got, want) and np.array_equal(np.array([logaddexp(b, a) for a, b in zip(x, y)]), want)
