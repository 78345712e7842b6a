"""Type-based split / merge moves (lexicon/type_moves.py): consistency and reversibility."""

import numpy as np
import pytest

from rescam.lexicon import pitman_yor
from rescam.lexicon.segmenter import Segmenter, SegmenterSettings
from rescam.lexicon.type_moves import (ACCEPTED, MERGE, MERGE_LEFT, MERGE_RIGHT, SPLIT, SPLIT_PREFIX,
                                       SPLIT_SUFFIX, apply_move, token_counts, type_move_sweep)

PHRASES = [("ko", "ko", "wa", "mi", "gi"), ("ko", "ko", "wa", "hi", "da", "ri"), ("mi", "gi", "da", "yo"),
           ("hi", "da", "ri", "da", "ne"), ("ko", "ko", "wa", "mi", "gi", "da", "yo")]


def _segmenter(seed=0, sweeps=3):
    units = sorted({u for p in PHRASES for u in p})
    seg = Segmenter(units, SegmenterSettings(sweeps=sweeps, resample_hyper=False), n_chains=1, seed=seed)
    seg.set_text(PHRASES * 4)
    seg.run(sweeps)
    return seg


def _check_consistent(seg, ch):
    st = ch.state
    n_tok = int(np.sum(ch.path_len))
    N = len(ch.path_len)
    assert int(np.sum(st.ctx_c)) == n_tok + N                # tokens + one EOS per utterance
    assert int(st.ctx_c[pitman_yor.BOS]) == N
    tok = token_counts(ch.path_words, ch.path_len, len(st.w_c))
    c = seg.corpus
    for n in range(N):
        L = ch.path_len[n]
        segs = ch.path_seg[n, :L]
        assert np.all(c.seg_word[segs] == ch.path_words[n, :L])
        assert c.seg_start[segs[0]] == 0 and c.seg_end[segs[-1]] == c.n_nodes[n] - 1
        assert np.all(c.seg_end[segs[:-1]] == c.seg_start[segs[1:]])
        assert np.all((segs >= c.seg_off[n]) & (segs < c.seg_off[n + 1]))
    # every word's tokens are the customers of its bigram entries
    for w in np.nonzero(tok)[0]:
        tot = 0
        for h in range(len(st.ctx_c)):
            e = pitman_yor.find_entry(st, h, w)
            if e != pitman_yor.EMPTY:
                tot += st.e_c[e]
        assert tot == tok[w]
    assert np.all(st.e_c[: st.n_entries[0]] >= 0) and np.all(st.tab_size >= 0)


def _paths(ch):
    """The active part of the path arrays (entries past path_len are stale scratch)."""
    return ch.path_len.copy(), [ch.path_seg[n, :L].copy() for n, L in enumerate(ch.path_len)], \
        [ch.path_words[n, :L].copy() for n, L in enumerate(ch.path_len)]


def _same(a, b):
    assert np.array_equal(a[0], b[0])
    for x, y in zip(a[1] + a[2], b[1] + b[2]):
        assert np.array_equal(x, y)


def _word(seg, spelling):
    return seg.vocab.lookup(spelling)


def test_sweep_keeps_counts_consistent():
    seg = _segmenter(seed=3)
    ch = seg.chains[0]
    pitman_yor.seed_numba(5)
    stats = np.zeros((6, 3), np.int64)
    for _ in range(5):
        type_move_sweep(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, n_proposals=50,
                        max_units=seg.settings.max_units, stats=stats)
        _check_consistent(seg, ch)
    assert stats[:, 2].sum() > 0          # something was accepted
    assert stats[:, 1].sum() > 0          # something was rejected


def _force_all_merged(seg, ch):
    """Put every utterance on the one-word-per-unit path, via the blocked state (remove/add)."""
    from rescam.lexicon import ffbs
    c = seg.corpus
    for n in range(c.n_utterances):
        ffbs.remove_path(ch.state, ch.path_words[n], ch.path_len[n])
        s0, s1 = c.seg_off[n], c.seg_off[n + 1]
        path = []
        node = 0
        while node != c.n_nodes[n] - 1:
            for s in range(s0, s1):
                if c.seg_start[s] == node and c.seg_end[s] == node + 1:
                    path.append(s)
                    node += 1
                    break
        L = len(path)
        ch.path_seg[n, :L] = path
        ch.path_words[n, :L] = c.seg_word[path]
        ch.path_len[n] = L
        ffbs.add_path(ch.state, ch.path_words[n], L)


@pytest.mark.parametrize("seed", [0, 1])
def test_split_then_merge_restores_paths(seed):
    seg = _segmenter(seed=seed)
    ch = seg.chains[0]
    pitman_yor.seed_numba(seed)
    mu = seg.settings.max_units
    tok = token_counts(ch.path_words, ch.path_len, len(ch.state.w_c))
    done = 0
    for w in np.nonzero(tok)[0]:
        L = len(seg.vocab.words[w])
        for j in range(1, L):
            before = _paths(ch)
            if apply_move(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, SPLIT, w, j,
                          max_units=mu, force=True) != ACCEPTED:
                continue
            _check_consistent(seg, ch)
            units = [seg.vocab.units[u] for u in seg.vocab.words[w]]
            w1, w2 = _word(seg, units[:j]), _word(seg, units[j:])
            assert apply_move(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, MERGE, w1, w2,
                              max_units=mu, force=True) == ACCEPTED
            _check_consistent(seg, ch)
            _same(before, _paths(ch))
            done += 1
    assert done > 0


def test_merge_then_split_restores_paths():
    seg = _segmenter(seed=2)
    ch = seg.chains[0]
    _force_all_merged(seg, ch)          # all single-unit words: many bigram types
    mu = seg.settings.max_units
    before = _paths(ch)
    a, b = _word(seg, ["hi"]), _word(seg, ["da"])
    assert apply_move(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, MERGE, a, b,
                      max_units=mu, force=True) == ACCEPTED
    _check_consistent(seg, ch)
    hida = _word(seg, ["hi", "da"])
    assert int(np.sum(ch.path_words == hida)) == 8
    assert apply_move(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, SPLIT, hida, 1,
                      max_units=mu, force=True) == ACCEPTED
    _same(before, _paths(ch))


@pytest.mark.parametrize("merge_mode,split_mode,unit,side", [(MERGE_LEFT, SPLIT_SUFFIX, "wa", 0),
                                                             (MERGE_RIGHT, SPLIT_PREFIX, "da", 1)])
def test_affix_merge_then_split_restores_paths(merge_mode, split_mode, unit, side):
    seg = _segmenter(seed=4)
    ch = seg.chains[0]
    _force_all_merged(seg, ch)
    mu = seg.settings.max_units
    before = _paths(ch)
    b = _word(seg, [unit])
    assert apply_move(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, merge_mode, b,
                      max_units=mu, force=True) == ACCEPTED
    _check_consistent(seg, ch)
    assert not np.any(ch.path_words[ch.path_len[:, None] > np.arange(ch.path_words.shape[1])] == b)
    # split it off again, drawn from one of the merged types
    if side == 0:
        w, j = _word(seg, ["ko", "wa"]), 1
    else:
        w, j = _word(seg, ["da", "yo"]), 1
    assert apply_move(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, split_mode, w, j,
                      max_units=mu, force=True) == ACCEPTED
    _check_consistent(seg, ch)
    _same(before, _paths(ch))


def test_not_proposed_when_pair_exists():
    seg = _segmenter(seed=2)
    ch = seg.chains[0]
    _force_all_merged(seg, ch)
    mu = seg.settings.max_units
    # merge (ko, ko) has a == b: never proposed
    ko = _word(seg, ["ko"])
    assert apply_move(ch.state, seg.corpus, ch.path_seg, ch.path_words, ch.path_len, MERGE, ko, ko,
                      max_units=mu, force=True) == -1


def _boundary_f(words, gold):
    def bounds(ws):
        out, c = set(), 0
        for w in ws[:-1]:
            c += len(w)
            out.add(c)
        return out
    tp = fp = fn = 0
    for u, g in zip(words, gold):
        b, gb = bounds(u), bounds(g)
        tp, fp, fn = tp + len(b & gb), fp + len(b - gb), fn + len(gb - b)
    p, r = tp / max(tp + fp, 1), tp / max(tp + fn, 1)
    return 2 * p * r / max(p + r, 1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_type_moves_raise_boundary_f(seed):
    """Experiment-1 phrases (seed 3, 5 scenes): mean boundary F of 10 chains after 200 sweeps."""
    from rescam.lexicon.phonemes import romaji_to_phonemes, syllabify, syllable_inventory
    from rescam.scenes import simulate_experiment1

    trans = [s.utterance.transcript for s in simulate_experiment1(3, 5).scenes]
    inv = tuple("".join(s) for s in syllable_inventory())
    utts = [tuple("".join(s) for s in syllabify(romaji_to_phonemes(t.replace(" ", "")))) for t in trans]
    gold = [t.split() for t in trans]

    f = {}
    for name, moves in (("plain", 0), ("moves", 20)):
        seg = Segmenter(inv, SegmenterSettings(sweeps=200, type_moves=moves), n_chains=10, seed=seed)
        seg.set_text(utts)
        seg.run(200)
        f[name] = np.mean([_boundary_f(lst, gold) for lst in seg.lists().words])
    assert f["moves"] > f["plain"], f


def test_type_indices_match_a_scan_of_the_state():
    """The moves read the word types with tokens from a sorted index and the bigram types from the
    paths (type_moves.active_types / _pair_types), not from scans of the whole vocabulary and
    hash table. Both must give what the scans give, in the same order: the moves' draws (the
    r-th type) and Hastings counts depend on it."""
    from rescam.lexicon.pipeline import syllable_units, text_units
    from rescam.lexicon.type_moves import _pair_types, active_types
    from rescam.scenes.simulate import simulate_experiment1

    scenes = simulate_experiment1(3, seed=0, per_concept=6).scenes      # 24 utterances, 19 patterns
    seg = Segmenter(syllable_units(), SegmenterSettings(sweeps=1, resample_hyper=False), n_chains=1, seed=3)
    seg.set_text(text_units([sc.utterance.transcript for sc in scenes], "syllable"))
    seg.run(1)
    ch = seg.chains[0]
    sizes = []
    for _ in range(6):                         # after sweeps with type moves accepted and rejected
        seg.run(1)
        st = ch.state
        tok = token_counts(ch.path_words, ch.path_len, len(st.w_c))
        act, nact = np.empty(len(tok), np.int64), np.zeros(1, np.int64)
        active_types(tok, act, nact)
        np.testing.assert_array_equal(act[:nact[0]], [w for w in range(2, len(tok)) if tok[w] > 0])
        scan = [j for j, key in enumerate(st.hkeys) if key != pitman_yor.EMPTY and key >> 32 >= 2
                and key & 0xFFFFFFFF >= 2 and st.e_c[st.hslot[j]] > 0]
        N, T = ch.path_words.shape
        slots = np.zeros(N * T, np.int64)
        n = _pair_types(st, ch.path_words, ch.path_len, ch.path_words, ch.path_len, np.zeros(N, np.bool_), slots)
        np.testing.assert_array_equal(slots[:n], scan)
        sizes.append(len(scan))
    assert max(sizes) >= 3, sizes              # the comparison saw a real choice of pair types
