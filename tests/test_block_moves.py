"""Block moves over mixed sites (lexicon/block_moves.py): consistency, reversibility, the selection
probability, and the stationary distribution against the blocked Gibbs sampler alone."""

import numpy as np
import pytest

from rescam.lexicon import block_moves as bm
from rescam.lexicon import pitman_yor
from rescam.lexicon.block_moves import ACCEPTED, apply_block_move, block_move_sweep, counts, log_select
from rescam.lexicon.segmenter import Segmenter, SegmenterSettings
from test_type_moves import _check_consistent, _force_all_merged, _segmenter, _word

# 'wa' stands alone, 'mae' stands alone, and 'wa mae' is said twice: the posterior of wamae
# against wa mae is near even, so a wrong Hastings term moves it (module docstring of the test).
BALANCED = [("wa", "ma", "e")] * 2 + [("ma", "e", "yo")] * 2 + [("wa", "da")] * 2 + [("wa",), ("ma", "e")]


def _spans(seg, ch, w, j):
    """Each site of (w, j) as (utterance, start node, end node)."""
    c = seg.corpus
    N, T = ch.path_seg.shape
    scratch = [np.zeros(N * T, np.int64) for _ in range(4)]
    n_opt = int(np.max(np.diff(c.out_ptr))) + 1
    k = bm.find_sites(ch.state, w, j, c.seg_off, c.node_off, c.seg_start, c.seg_end, c.seg_word, c.out_ptr,
                      ch.path_seg, ch.path_words, ch.path_len, *scratch, np.zeros(n_opt, np.int64),
                      np.zeros(n_opt, np.int64))
    utt, _, _, g = scratch[0][:k], scratch[1][:k], scratch[2][:k], scratch[3][:k]
    return sorted(zip(utt.tolist(), c.seg_start[g].tolist(), c.seg_end[g].tolist()))


def test_block_moves_keep_counts_consistent():
    seg = _segmenter(seed=1)
    ch = seg.chains[0]
    pitman_yor.seed_numba(11)
    stats = np.zeros(3, np.int64)
    for _ in range(20):
        block_move_sweep(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, n_proposals=10,
                         max_units=seg.settings.max_units, stats=stats)
        _check_consistent(seg, ch)
    assert stats[2] > 0 and stats[1] + stats[2] > 20       # moves were made and some accepted


def test_a_move_keeps_its_sites():
    """Reversibility: the sites (spans) of a triple are the same before and after any move, and
    the counts of the selection probability change as the module docstring says.  (On this corpus
    the sequential proposal flips whole types: its first site's form carries the others.)"""
    seg = _segmenter(seed=3)
    ch = seg.chains[0]
    _force_all_merged(seg, ch)          # every unit a word: each triple starts with pairs only
    pitman_yor.seed_numba(5)
    tried = 0
    changed = 0
    for spelling, j in ((("mi", "gi"), 1), (("hi", "da"), 1), (("da", "yo"), 1), (("ko", "wa"), 1)):
        w = _word(seg, spelling)
        if w is None:
            continue
        for _ in range(6):
            before = _spans(seg, ch, w, j)
            T0, nw0, np0 = counts(ch.state, ch.path_words, ch.path_len, w, j)
            if apply_block_move(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, w, j,
                                force=True) != ACCEPTED:
                continue
            _check_consistent(seg, ch)
            assert _spans(seg, ch, w, j) == before
            T1, nw1, np1 = counts(ch.state, ch.path_words, ch.path_len, w, j)
            assert T1 - T0 == np1 - np0 == nw0 - nw1        # each site split adds one token and one pair
            changed += int(nw1 != nw0)
            tried += 1
    assert tried >= 6 and changed >= 3                       # forms were flipped both ways


def test_selection_probability_matches_the_picking_rule():
    """exp(log_select) against the frequency with which ``_pick`` draws each triple."""
    seg = _segmenter(seed=0)
    ch, c = seg.chains[0], seg.corpus
    pitman_yor.seed_numba(7)
    choice = np.zeros(2, np.int64)
    draws = 40_000
    freq: dict[tuple[int, int], int] = {}
    for _ in range(draws):
        bm._pick(ch.state, 8, c.seg_off, c.node_off, c.seg_start, c.seg_end, c.seg_word, c.out_ptr, ch.path_seg,
                 ch.path_words, ch.path_len, choice)
        if choice[0] >= 0:
            key = (int(choice[0]), int(choice[1]))
            freq[key] = freq.get(key, 0) + 1
    assert len(freq) >= 5
    for (w, j), n in freq.items():
        T, n_w, n_pair = counts(ch.state, ch.path_words, ch.path_len, w, j)
        p = float(np.exp(log_select(T, n_w, n_pair, len(seg.vocab.words[w]))))
        # binomial sd of the frequency; 4.5 sd over <= 40 triples leaves a false alarm below 1e-3
        assert abs(n / draws - p) <= 4.5 * np.sqrt(p * (1 - p) / draws) + 1e-9, (seg.vocab.spell(w), j)


def _chain_stats(block: int, seed: int, sweeps: int = 3000, burn: int = 200) -> np.ndarray:
    units = sorted({u for p in BALANCED for u in p})
    s = SegmenterSettings(sweeps=sweeps, resample_hyper=False, type_moves=0, block_moves=block)
    seg = Segmenter(units, s, n_chains=1, seed=seed)
    seg.set_text(BALANCED)
    out = []
    for i in range(sweeps):
        seg.run(1)
        if i >= burn:
            toks = [w for u in seg.lists().words[0] for w in u]
            out.append([toks.count("wamae"), toks.count("mae")])
    return np.asarray(out, float).mean(axis=0)


def test_block_moves_leave_the_posterior_unchanged():
    """The blocked Gibbs sampler alone and with block moves target the same posterior: the mean
    number of 'wamae' and 'mae' tokens agree.  Seeds are fixed; chains are independent, so the
    standard error is that of the chain means, and 4 standard errors of the difference bound it.

    Measured on this corpus: the blocked sampler alone gives 0.40 'wamae' tokens on average (these
    10 chains), with block moves 0.43 (these 6), 1.4 standard errors (0.022) apart.  With the move
    broken on purpose (6 chains of 3000 sweeps each) the mean falls to 0.20 without the
    q(x|y) / q(y|x) term and rises to 0.53 without the selection ratio, so either error fails this
    test.  The blocked sampler alone mixes slowly here, hence its longer chains.
    """
    gibbs = np.array([_chain_stats(0, seed, sweeps=6000) for seed in range(10)])
    block = np.array([_chain_stats(5, seed) for seed in range(100, 106)])
    se = np.sqrt(gibbs.var(axis=0, ddof=1) / len(gibbs) + block.var(axis=0, ddof=1) / len(block))
    diff = np.abs(gibbs.mean(axis=0) - block.mean(axis=0))
    assert np.all(diff <= 4 * se), (gibbs.mean(axis=0), block.mean(axis=0), se)
    assert 0.25 < block.mean(axis=0)[0] < 0.65              # the posterior is mixed, as designed


def test_config_sets_block_moves():
    from rescam.config import load_config
    from rescam.lexicon.pipeline import settings_from_config
    assert settings_from_config(load_config(None, {})).block_moves == 0
    assert settings_from_config(load_config(None, {"segmentation.block_moves": 7})).block_moves == 7


def test_negative_block_moves_is_an_error():
    from rescam.config import ConfigError, load_config
    with pytest.raises(ValueError, match="block_moves"):
        SegmenterSettings(block_moves=-1)
    with pytest.raises(ConfigError, match="block_moves"):
        load_config(None, {"segmentation.block_moves": -1})


def test_module_example_runs():
    import doctest

    result = doctest.testmod(bm)
    assert result.attempted >= 4 and result.failed == 0
