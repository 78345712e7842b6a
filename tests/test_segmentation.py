"""Lattice word segmentation: exactness of FFBS, Numba vs pure-Python reference, counts, input checks.

All tests use fixed seeds, so every statistical check below is deterministic; the tolerances
say how often a *correct* sampler would fail them for a random seed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from rescam.config import ConfigError, config_to_toml, load_config
from rescam.lexicon import ffbs
from rescam.lexicon import pitman_yor as py
from rescam.lexicon.lattice import Lattice, LatticeError
from rescam.lexicon.pitman_yor import BOS, EOS
from rescam.lexicon.recognizer import SimulatedRecognizer, corpus_phonemes
from rescam.lexicon.phonemes import JULIUS_PHONEMES, syllabify
from rescam.lexicon.pipeline import settings_from_config
from rescam.lexicon.recognition import syllable_label
from rescam.lexicon.segmenter import Segmenter, SegmenterSettings
from rescam.lexicon.segmenter_reference import ReferenceHPY, ReferenceSegmenter, reference_log_z
from rescam.lexicon.segments import Vocabulary, _topological_renumbering, corpus_segments
from rescam.scenes import simulate_experiment1

UNITS = ("a", "i", "u", "k", "s")
FIXED_UTTERANCES = [[("k", "a"), ("s", "i")], [("k", "a"), ("k", "i")], [("s", "a")], [("k", "a"), ("i",)]]


# ---------------------------------------------------------------------- helpers
def _fixed_model(lattices, max_units=6, max_paths=64, fixed_utterances=FIXED_UTTERANCES):
    """Segments of ``lattices`` and an HPY state holding ``fixed_utterances`` (seating seed 123)."""
    vocab = Vocabulary(UNITS)
    cs = corpus_segments(lattices, vocab, max_units=max_units, max_paths=max_paths)
    fixed = [[vocab.intern(tuple(vocab.unit_id[u] for u in w)) for w in utt] for utt in fixed_utterances]
    w_off, w_units = vocab.arrays()
    st = py.new_state(len(UNITS), w_off, w_units, pool=512, hash_size=256, d0=0.4, theta0=1.5, lam=1.5,
                      g_eos=0.2)
    py.seed_numba(123)
    for words in fixed:
        ffbs.add_path(st, np.array(words, np.int64), len(words))
    assert st.ctx_c.sum() > 0
    return vocab, cs, st


def _slices(cs, n):
    s0, s1 = cs.seg_off[n], cs.seg_off[n + 1]
    v0, v1 = cs.node_off[n], cs.node_off[n + 1]
    return dict(n_nodes=int(cs.n_nodes[n]), seg_start=cs.seg_start[s0:s1], seg_word=cs.seg_word[s0:s1],
                seg_ac=cs.seg_ac[s0:s1], out_ptr=cs.out_ptr[v0 + n: v1 + n + 1],
                in_ptr=cs.in_ptr[v0 + n: v1 + n + 1], in_idx=cs.in_idx[s0:s1])


def _forward(st, cs, n, inv_temp=1.0, fill=np.nan):
    u = _slices(cs, n)
    S = len(u["seg_word"])
    alpha, p1 = np.full(S, fill), np.full(S, fill)
    lz = ffbs.forward(st, u["n_nodes"], u["seg_start"], u["seg_word"], u["seg_ac"], u["out_ptr"], u["in_ptr"],
                      u["in_idx"], inv_temp, alpha, p1)
    return lz, alpha, p1


def _draw(st, cs, n, alpha, p1, n_draws, seed, inv_temp=1.0):
    """Counter of sampled segment sequences, as keys ((start, end, word), ...)."""
    u = _slices(cs, n)
    out = np.zeros(64, np.int64)
    wts = np.zeros(max(cs.max_in_degree(), 1))
    s0 = cs.seg_off[n]
    py.seed_numba(seed)
    counts: dict = {}
    for _ in range(n_draws):
        m = ffbs.backward_sample(st, u["n_nodes"], u["seg_start"], u["seg_word"], u["in_ptr"], u["in_idx"],
                                 inv_temp, alpha, p1, out, wts)
        key = tuple((int(cs.seg_start[s0 + s]), int(cs.seg_end[s0 + s]), int(cs.seg_word[s0 + s]))
                    for s in out[:m])
        counts[key] = counts.get(key, 0) + 1
    return counts


def _lm_logprob(st, words):
    """log p(w_1 .. w_m, EOS) with the compiled predictive functions (fixed counts)."""
    lp, h = 0.0, BOS
    for w in list(words) + [EOS]:
        lp += math.log(py.p_bigram(st, h, w, py.p_unigram(st, w, py.base_word(st, w))))
        h = w
    return lp


def _arc_paths(lat):
    out = lat.out_arcs()
    paths = []

    def rec(v, acc):
        if v == lat.end:
            paths.append(acc)
            return
        for a in out[v]:
            rec(int(lat.dst[a]), acc + [a])

    rec(lat.start, [])
    return paths


def _brute_force(lat, vocab, st, inv_temp=1.0):
    """Unnormalised log-probability of every segment sequence, by enumerating (arc path,
    segmentation) pairs: prod exp(ac) p(w | h) ... p(EOS | w) on the fixed counts."""
    renum = _topological_renumbering(lat)
    logp: dict = {}
    for arcs in _arc_paths(lat):
        k = len(arcs)
        ac = sum(float(lat.ac[a] + lat.lm[a]) for a in arcs)
        for mask in range(2 ** (k - 1)):
            cuts = [0] + [i + 1 for i in range(k - 1) if mask >> i & 1] + [k]
            key, words = [], []
            for a, b in zip(cuts[:-1], cuts[1:]):
                w = vocab.lookup([lat.labels[x] for x in arcs[a:b]])
                assert w is not None
                words.append(w)
                key.append((int(renum[lat.src[arcs[a]]]), int(renum[lat.dst[arcs[b - 1]]]), w))
            val = ac + _lm_logprob(st, words)
            key = tuple(key)
            logp[key] = val if key not in logp else float(np.logaddexp(logp[key], val))
    # annealing tempers the target over segment sequences (what the sampler draws): arc paths
    # merged into one segment sequence are summed first, then raised to inv_temp
    return {k: inv_temp * v for k, v in logp.items()}


def _diamond():
    """Two competing sub-paths (one pair with equal labels, merged into one segment) + a linear tail."""
    src = [0, 0, 0, 1, 2, 2, 3, 4]
    dst = [1, 2, 2, 3, 3, 3, 4, 5]
    lab = ["k", "s", "k", "a", "a", "i", "k", "i"]
    ac = [-0.3, -1.0, -0.8, -0.2, -0.4, -1.2, -0.1, -0.3]
    return Lattice(n_nodes=6, src=src, dst=dst, labels=lab, ac=ac, name="diamond")


def _check_counts(st, path_words, path_len):
    """Every count of the state agrees with the current paths and with the table seating."""
    N = len(path_len)
    n_tokens = int(path_len.sum()) + N
    assert int(st.ctx_c.sum()) == n_tokens
    for name in ("e_c", "e_t", "ctx_c", "ctx_t", "w_c", "w_t", "b_c", "b_t", "bctx_c", "bctx_t", "u_c", "u_t",
                 "tot1", "tot3", "tab_size"):
        assert getattr(st, name).min() >= 0, name
    # bigram counts from the paths
    bigrams: dict = {}
    for n in range(N):
        h = BOS
        for w in list(path_words[n, :path_len[n]]) + [EOS]:
            bigrams[(h, int(w))] = bigrams.get((h, int(w)), 0) + 1
            h = int(w)
    seen = 0
    for h, w in bigrams:
        e = py.find_entry(st, h, w)
        assert e != py.EMPTY
        assert st.e_c[e] == bigrams[(h, w)]
        seen += 1
    n_e = int(st.n_entries[0])
    assert int(st.e_c[:n_e].sum()) == n_tokens          # entries of no current bigram are empty
    m = ReferenceHPY.from_state(st, None)
    # tables <= customers, every table non-empty, per-entry totals match the arrays
    for lvl, tables in enumerate(m.tables):
        for key, tabs in tables.items():
            assert all(t >= 1 for t in tabs)
            assert len(tabs) <= sum(tabs)
    for (h, w), tabs in m.tables[0].items():
        e = py.find_entry(st, h, w)
        assert (st.e_c[e], st.e_t[e]) == (sum(tabs), len(tabs))
    assert np.all(st.e_t[:n_e] <= st.e_c[:n_e])
    # a table of a level sends one customer to its parent
    assert int(st.tot1[0]) == int(st.ctx_t.sum()) == int(st.w_c.sum())
    tables_of_word = np.zeros(len(st.w_c), np.int64)
    for j in np.nonzero(st.hkeys != py.EMPTY)[0]:
        tables_of_word[int(st.hkeys[j]) & 0xFFFFFFFF] += st.e_t[st.hslot[j]]
    np.testing.assert_array_equal(st.w_c, tables_of_word)
    U = len(st.u_c)
    spelled = sum(int(st.w_t[w]) * int(st.w_off[w + 1] - st.w_off[w]) for w in range(2, len(st.w_t)))
    assert int(st.bctx_c.sum()) == int(st.b_c.sum()) == spelled
    assert int(st.bctx_c[U]) == int(st.w_t[2:].sum())   # one word-initial unit per G0 draw
    for u in range(U):
        assert st.u_c[u] == st.b_t[u::U].sum()
    assert int(st.tot3[0]) == int(st.u_c.sum()) == int(st.b_t.sum())
    assert int(st.tot3[1]) == int(st.u_t.sum())
    assert np.all(st.w_t <= st.w_c) and np.all(st.b_t <= st.b_c) and np.all(st.u_t <= st.u_c)
    # the table pool: occupied tables + free stack = pool
    assert int(np.count_nonzero(st.tab_size)) + int(st.n_free[0]) == len(st.tab_size)


def _experiment_syllables(n=None):
    ss = simulate_experiment1(4, seed=0)
    _, utts = corpus_phonemes(ss)
    sylls = [tuple(syllable_label(s) for s in syllabify(u)) for u in utts]
    units = tuple(sorted({s for u in sylls for s in u}))
    return units, sylls[:n] if n else sylls


# ---------------------------------------------------------------------- exactness of FFBS
@pytest.mark.parametrize("inv_temp", [1.0, 0.5])
def test_forward_log_z_matches_brute_force(inv_temp):
    lat = _diamond()
    vocab, cs, st = _fixed_model([lat])
    logp = _brute_force(lat, vocab, st, inv_temp)
    lz, _, _ = _forward(st, cs, 0, inv_temp)
    # both sides use the same predictive functions on the same counts; they differ only by the
    # rounding of ~40 log-adds (~1e-15 each), so 1e-9 leaves a wide margin yet catches any
    # missing or doubled path (each contributes >= 1e-4 of Z here)
    brute = float(np.logaddexp.reduce(list(logp.values())))
    assert len(logp) >= 30
    assert lz == pytest.approx(brute, abs=1e-9)


def test_backward_samples_match_brute_force_posterior():
    lat = _diamond()
    vocab, cs, st = _fixed_model([lat])
    logp = _brute_force(lat, vocab, st)
    lz, alpha, p1 = _forward(st, cs, 0)
    n_draws = 60_000
    # forward/backward leave the counts alone, so all draws share one forward pass
    counts = _draw(st, cs, 0, alpha, p1, n_draws, seed=2024)
    assert set(counts) <= set(logp)                    # only sequences the model allows
    keys = sorted(logp, key=lambda k: -logp[k])
    probs = np.exp(np.array([logp[k] for k in keys]) - lz)
    assert probs.sum() == pytest.approx(1.0, abs=1e-9)
    obs = np.array([counts.get(k, 0) for k in keys], float)
    exp_ = probs * n_draws
    # pool the categories expected < 5 times so the chi-square approximation holds
    big = exp_ >= 5
    obs_p = np.append(obs[big], obs[~big].sum())
    exp_p = np.append(exp_[big], exp_[~big].sum())
    if exp_p[-1] < 5:
        obs_p, exp_p = obs_p[:-1], exp_p[:-1]
        exp_p *= obs_p.sum() / exp_p.sum()
    p_value = stats.chisquare(obs_p, exp_p).pvalue
    # an exact sampler fails this with probability 1e-4 for a random seed (fixed seed here); a
    # sampler off by 1% total variation would give chi2 ~ N * 4 TV^2 / p-ish >> the 1e-4 quantile
    assert p_value > 1e-4, p_value
    # and total variation within 4x its expected size sum_i sqrt(p_i (1 - p_i) / (2 pi N))
    tv = 0.5 * np.abs(obs / n_draws - probs).sum()
    tv_expected = np.sum(np.sqrt(probs * (1 - probs) / (2 * np.pi * n_draws)))
    assert tv < 4 * tv_expected, (tv, tv_expected)


def _two_path_lattice(ac_b):
    """Exactly two paths, k a i and s i, sharing the last arc: the segment 'i' (2 -> 3) has
    predecessors from both paths (ka, a, s), so a max there drops one path's share."""
    return Lattice(n_nodes=4, src=[0, 1, 0, 2], dst=[1, 2, 2, 3], labels=["k", "a", "s", "i"],
                   ac=[-0.5, -0.5, ac_b, -0.5], name="two-path")


def _is_path_b(vocab, key):
    return vocab.words[key[0][2]][0] == vocab.unit_id["s"]


def _max_forward_distribution(st, cs, vocab):
    """P(path A) when the forward log-add is replaced by a max (latticelm-style), exactly."""
    u = _slices(cs, 0)
    start, word, ac = u["seg_start"], u["seg_word"], u["seg_ac"]
    in_ptr, in_idx = u["in_ptr"], u["in_idx"]
    nn = u["n_nodes"]

    def lp(h, w):
        return math.log(py.p_bigram(st, h, w, py.p_unigram(st, w, py.base_word(st, w))))

    alpha = [-math.inf] * len(word)
    for s in range(len(word)):                        # segments are sorted by start node
        if start[s] == 0:
            alpha[s] = ac[s] + lp(BOS, word[s])
        else:
            preds = in_idx[in_ptr[start[s]]: in_ptr[start[s] + 1]]
            alpha[s] = ac[s] + max(alpha[j] + lp(word[j], word[s]) for j in preds)

    def normalise(ws):
        m = max(ws)
        e = [math.exp(x - m) for x in ws]
        return [x / sum(e) for x in e]

    dist: dict = {}

    def rec(cur, prob, suffix):
        if start[cur] == 0:
            key = tuple((int(start[s]), int(cs.seg_end[s]), int(word[s])) for s in [cur] + suffix)
            dist[key] = dist.get(key, 0.0) + prob
            return
        preds = list(in_idx[in_ptr[start[cur]]: in_ptr[start[cur] + 1]])
        for j, q in zip(preds, normalise([alpha[j] + lp(word[j], word[cur]) for j in preds])):
            rec(j, prob * q, [cur] + suffix)

    last = list(in_idx[in_ptr[nn - 1]: in_ptr[nn]])
    for j, q in zip(last, normalise([alpha[j] + lp(word[j], EOS) for j in last])):
        rec(j, q, [])
    return sum(p for k, p in dist.items() if not _is_path_b(vocab, k))


#: fixed counts under which path B's mass is split between "si" and "s i", so that the max at
#: the shared segment "i" visibly changes the path distribution
TWO_PATH_UTTERANCES = [[("s", "i")], [("s",), ("i",)], [("k", "a"), ("i",)], [("s", "i")]]


def test_two_path_posterior_and_max_variant_differs():
    # set path B's score so that the model posterior is exactly P(A) = 0.3, P(B) = 0.7
    lat0 = _two_path_lattice(0.0)
    vocab0, _, st0 = _fixed_model([lat0], fixed_utterances=TWO_PATH_UTTERANCES)
    logp = _brute_force(lat0, vocab0, st0)
    za = np.logaddexp.reduce([v for k, v in logp.items() if not _is_path_b(vocab0, k)])
    zb = np.logaddexp.reduce([v for k, v in logp.items() if _is_path_b(vocab0, k)])
    ac_b = float(math.log(0.7 / 0.3) + za - zb)
    lat = _two_path_lattice(ac_b)
    vocab, cs, st = _fixed_model([lat], fixed_utterances=TWO_PATH_UTTERANCES)
    logp = _brute_force(lat, vocab, st)
    lz, alpha, p1 = _forward(st, cs, 0)
    p_a = 1.0 - math.exp(np.logaddexp.reduce([v for k, v in logp.items() if _is_path_b(vocab, k)]) - lz)
    assert p_a == pytest.approx(0.3, abs=1e-9)
    n_draws = 40_000
    counts = _draw(st, cs, 0, alpha, p1, n_draws, seed=7)
    freq_a = sum(c for k, c in counts.items() if not _is_path_b(vocab, k)) / n_draws
    sigma = math.sqrt(0.3 * 0.7 / n_draws)            # binomial sd of the frequency, 0.0023
    # 4.5 sd: a correct sampler fails with probability 7e-6 for a random seed
    assert abs(freq_a - 0.3) < 4.5 * sigma, freq_a
    p_max = _max_forward_distribution(st, cs, vocab)
    print(f"P(A): model 0.3, sampled {freq_a:.4f}, max-forward variant {p_max:.4f}")
    # the max variant samples a different distribution, > 10 sd away, so this test tells them apart
    assert abs(p_max - 0.3) > 10 * sigma, p_max
    assert abs(freq_a - p_max) > 5 * sigma


def test_forward_ignores_scratch_of_unreachable_nodes():
    # max_paths=1 prunes the segment 'k'(0 -> 2) and 's', leaving node 2 with no incoming segment;
    # its outgoing segments must get alpha = -inf whatever the scratch array held (regression:
    # forward used to leave them uninitialised, so log Z depended on the previous utterance)
    lat = Lattice(n_nodes=4, src=[0, 0, 1, 2], dst=[1, 2, 3, 3], labels=["k", "s", "a", "i"],
                  ac=[-1.0, -2.0, -0.5, -0.5], name="pruned")
    vocab, cs, st = _fixed_model([lat], max_units=3, max_paths=1)
    u = _slices(cs, 0)
    assert any(u["in_ptr"][v] == u["in_ptr"][v + 1] for v in range(1, u["n_nodes"] - 1))
    results = [_forward(st, cs, 0, fill=f)[0] for f in (0.0, 50.0, np.nan, -np.inf)]
    assert all(r == results[-1] for r in results), results
    ref = ReferenceHPY.from_state(st, vocab.words)
    assert results[0] == pytest.approx(reference_log_z(ref, cs, 0), rel=1e-12)


# ---------------------------------------------------------------------- Numba vs reference
def _phoneme_lattices(n, per=0.2, density=1.5, seed=3):
    ss = simulate_experiment1(4, seed=0)
    names, utts = corpus_phonemes(ss)
    return SimulatedRecognizer(per=per, density=density).recognize_corpus(utts[:n], names[:n], seed=seed)


def test_numba_and_reference_log_z_agree_on_identical_counts():
    lats = _phoneme_lattices(10)
    seg = Segmenter(JULIUS_PHONEMES, SegmenterSettings(max_units=6, resample_hyper=True), n_chains=1, seed=1)
    seg.set_corpus(lats)
    seg.run(3)
    st = seg.chains[0].state
    ref = ReferenceHPY.from_state(st, seg.vocab.words)
    for n in range(seg.corpus.n_utterances):
        for inv_temp in (1.0, 0.4):
            lz = _forward(st, seg.corpus, n, inv_temp)[0]
            # same expressions in the same order: equal up to libm differences, so 1e-12 relative
            assert reference_log_z(ref, seg.corpus, n, inv_temp) == pytest.approx(lz, rel=1e-12, abs=1e-12)
        assert reference_log_z(st, seg.corpus, n, words=seg.vocab.words) == pytest.approx(
            _forward(st, seg.corpus, n)[0], rel=1e-12)


def test_memoised_unigram_probs_equal_the_per_segment_ones_bit_for_bit():
    # the sweep uses unigram_probs + forward_given_p1; the draws stay those of forward() only if the
    # values are identical, not merely close.  max_units=10 reaches words longer than the Poisson
    # table (9 units and more), and resampled hyperparameters move the length mean off its start.
    lats = _phoneme_lattices(10)
    seg = Segmenter(JULIUS_PHONEMES, SegmenterSettings(max_units=10, resample_hyper=True), n_chains=1, seed=2)
    seg.set_corpus(lats)
    seg.run(3)
    st, c = seg.chains[0].state, seg.corpus
    memo, stamp, pois = ffbs.unit_memo(st)
    assert np.diff(st.w_off)[c.seg_word].max() > len(pois)      # the fallback branch is reached
    for n in range(c.n_utterances):
        lz, alpha, p1 = _forward(st, c, n)
        u = _slices(c, n)
        p1_memo = np.full_like(p1, np.nan)
        ffbs.unigram_probs(st, u["seg_word"], p1_memo, memo, stamp, pois)
        np.testing.assert_array_equal(p1_memo, p1)
        alpha2 = np.full_like(alpha, np.nan)
        lz2 = ffbs.forward_given_p1(st, u["n_nodes"], u["seg_word"], u["seg_ac"], u["out_ptr"], u["in_ptr"],
                                    u["in_idx"], 1.0, alpha2, p1_memo)
        assert lz2 == lz
        np.testing.assert_array_equal(alpha2, alpha)


def test_reference_follows_numba_chain_draw_for_draw():
    lats = _phoneme_lattices(8)
    s = SegmenterSettings(max_units=6, resample_hyper=False, anneal_sweeps=2, type_moves=0)
    a = Segmenter(JULIUS_PHONEMES, s, n_chains=3, seed=11)
    b = ReferenceSegmenter(JULIUS_PHONEMES, s, seed=11)
    a.set_corpus(lats)
    b.set_corpus(lats)
    za, zb = a.run(4)[0], b.run(4)[0]
    # the same uniforms (Numba's MT19937 = RandomState) and the same arithmetic: identical chains
    np.testing.assert_allclose(za, zb, rtol=1e-12)
    assert a.lists().words[0] == b.lists().words[0]
    assert ReferenceHPY.from_state(a.chains[0].state, a.vocab.words).seating() == b.model.seating()


def test_reference_refuses_hyper_resampling():
    with pytest.raises(ValueError, match="resample_hyper"):
        ReferenceSegmenter(UNITS, SegmenterSettings())


# ---------------------------------------------------------------------- counts, seeds, chains
def test_counts_consistent_after_sweeps_and_warm_restart():
    lats = _phoneme_lattices(12)
    seg = Segmenter(JULIUS_PHONEMES, SegmenterSettings(max_units=6, anneal_sweeps=2), n_chains=2, seed=4)
    seg.set_corpus(lats)
    seg.run(4)
    for ch in seg.chains:
        _check_counts(ch.state, ch.path_words, ch.path_len)
    # new lattices for the same utterances (warm start): old words are removed on the next sweep
    seg.set_corpus(_phoneme_lattices(12, per=0.3, density=2.0, seed=9))
    seg.run(2)
    for ch in seg.chains:
        _check_counts(ch.state, ch.path_words, ch.path_len)
        # each path spells a start-to-end path of its lattice: its segments chain node to node
        c = seg.corpus
        for n in range(c.n_utterances):
            segs = ch.path_seg[n, :ch.path_len[n]]
            assert c.seg_start[segs[0]] == 0 and c.seg_end[segs[-1]] == c.n_nodes[n] - 1
            assert np.all(c.seg_end[segs[:-1]] == c.seg_start[segs[1:]])
            assert np.all((segs >= c.seg_off[n]) & (segs < c.seg_off[n + 1]))


def test_same_seed_same_lists_and_chains_differ():
    units, sylls = _experiment_syllables()
    s = SegmenterSettings(sweeps=5)
    runs = []
    for _ in range(2):
        seg = Segmenter(units, s, n_chains=3, seed=21)
        seg.set_text(sylls)
        seg.run()
        runs.append(seg.lists())
    assert runs[0].words == runs[1].words
    lists = runs[0].words
    assert lists[0] != lists[1] and lists[1] != lists[2] and lists[0] != lists[2]
    # every list re-spells each utterance exactly (text input: segmentation only)
    for lst in lists:
        assert ["".join(u) for u in lst] == ["".join(u) for u in sylls]
    seg = Segmenter(units, s, n_chains=3, seed=22)
    seg.set_text(sylls)
    seg.run()
    assert seg.lists().words != lists


# ---------------------------------------------------------------------- bad input
def test_empty_utterance_is_rejected_with_its_name():
    seg = Segmenter(UNITS, n_chains=1)
    with pytest.raises(LatticeError, match="utt0001.*empty"):
        seg.set_text([("a", "k"), ()])
    with pytest.raises(LatticeError, match="utt0001.*empty"):
        ReferenceSegmenter(UNITS, SegmenterSettings(resample_hyper=False, type_moves=0)).set_text([("a",), ()])


def test_unknown_label_names_lattice_and_label():
    lat = Lattice.linear(("k", "a", "z"), name="scene_042")
    seg = Segmenter(UNITS, n_chains=1)
    with pytest.raises(LatticeError, match=r"scene_042.*'z'"):
        seg.set_corpus([lat])


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="max_units"):
        SegmenterSettings(max_units=0)
    with pytest.raises(ValueError, match="max_paths"):
        SegmenterSettings(max_paths=0)
    with pytest.raises(ValueError, match="bigram_strength_prior"):
        SegmenterSettings(bigram_strength_prior=(0.0, 1.0))


def test_bigram_strength_prior_sets_level_0_alone():
    # Gamma(2000, 1) has mean 2000 and sd 45: a posterior over theta from 10 utterances' tables
    # cannot move it far, and the other levels keep Gamma(10, 1) (mean 10), so theta_0 above 1000
    # and the rest below 100 holds for any seed; with the prior on every level it would not.
    lats = _phoneme_lattices(10)
    s = SegmenterSettings(max_units=6, resample_hyper=True, bigram_strength_prior=(2000.0, 1.0))
    seg = Segmenter(JULIUS_PHONEMES, s, n_chains=2, seed=4)
    seg.set_corpus(lats)
    seg.run(3)
    for hyper in seg.hyperparameters():
        assert hyper["strength"][0] > 1000
        assert max(hyper["strength"][1:]) < 100
    np.testing.assert_array_equal(seg._hyper_prior()[1:], np.tile([1.0, 1.0, 10.0, 1.0], (3, 1)))


def test_bigram_strength_from_config(tmp_path):
    cfg = load_config(None, {"segmentation.bigram_strength_shape": 1.0, "segmentation.bigram_strength_rate": 2.0})
    assert settings_from_config(cfg).bigram_strength_prior == (1.0, 2.0)
    assert settings_from_config(load_config()).bigram_strength_prior is None
    for c in (cfg, load_config()):      # unset (None) is left out of the TOML, which has no null
        path = tmp_path / "c.toml"
        path.write_text(config_to_toml(c))
        assert load_config(path) == c
    with pytest.raises(ConfigError, match="bigram_strength_shape"):
        load_config(None, {"segmentation.bigram_strength_shape": 0.0})
