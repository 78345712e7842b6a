"""Type-based split / merge Metropolis-Hastings moves for the word segmenter.

The blocked Gibbs sampler of ``ffbs.py`` resamples one utterance at a time.  On a corpus of
repeated phrases it gets stuck in modes where a wrong word *type* is shared by many
utterances (``wa|migi`` spelled as one word ``wamigi`` everywhere, or ``kokononamae wa`` instead
of ``kokononamaewa``): changing one token alone costs a new-word penalty that the other tokens
keep paying, so the chain never leaves.  These moves change all tokens of a type at once
(in the spirit of Liang, Jordan & Klein 2010, "Type-based MCMC", and of split-merge moves for
segmentation):

* **split** ``w -> (w1, w2)``: pick a word type ``w`` uniformly among the types with at least
  one token and at least two units, and a split point uniformly among its ``len(w) - 1``; every
  token of ``w`` becomes the two tokens ``w1 w2``.  It is proposed only if ``w1 != w2``, no
  adjacent ``(w1, w2)`` token pair exists yet, and every token can be split in its own
  utterance's segment table (segments ``a -> m`` spelling ``w1`` and ``m -> b`` spelling ``w2``
  for the token's ``a -> b``; with several intermediate nodes ``m`` (lattices) one is drawn
  uniformly and the count enters the Hastings ratio).
* **merge** ``(a, b) -> ab``: pick an adjacent bigram type uniformly among the word-word
  bigram types with tokens (BOS / EOS excluded); every adjacent ``a b`` becomes ``ab``.  It is
  proposed only if ``a != b``, ``len(a) + len(b) <= max_units``, no token of ``ab`` exists yet,
  and every pair's utterance has the segment spanning both (same start and end nodes).

Under these conditions merge is the exact inverse of split and vice versa (``a != b`` rules
out overlapping pairs such as ``a a a``).  A move that is "not proposed" is a proposal of the
current state (a rejection), which keeps the chain reversible.

Acceptance: the affected utterances' words are removed from the state, measuring the
chain-rule probability ``prod_i p(x_i | x_<i)`` of the current configuration (removal in
reverse order: each removed token's predictive probability is taken right after its removal,
which is the probability of re-adding the tokens forward); the proposed configuration is
then added, measuring the same product; the ratio is multiplied by the acoustic score change
(``seg_ac``, already scaled by ``acoustic_scale``) and by the Hastings correction
``q(y -> x) / q(x -> y)`` (number of split candidate types and split points, number of
intermediate nodes, number of merge candidate bigram types in each direction).  On rejection
the proposed words are removed and the current ones added back.

Approximation: the HPY state keeps one seating arrangement; the chain-rule products above are
computed with sampled seatings (each ``add_bigram`` / ``remove_bigram`` draws tables), so they
are one-sample unbiased estimates of the collapsed marginals, not the marginals themselves.
Using fresh estimates for both the current and the proposed configuration makes this the
usual "Monte Carlo within Metropolis" approximation of exact MH used by collapsed HPY
samplers (the same kind of approximation as the blocked sampler's forward pass, which ignores
the counts of the utterance's own words).

All randomness comes from Numba's generator (seeded per sweep by ``pitman_yor.seed_numba`` in
``Segmenter._sweep``), so runs stay reproducible.  Words are never created: every product of
a move must be a segment of its utterance, so its word is already interned in the
``Vocabulary`` and the state arrays (grown by ``set_corpus``) already have room for it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rescam.lexicon.ffbs import add_path, remove_path
from rescam.lexicon.pitman_yor import (BOS, EMPTY, EOS, _probe, add_bigram, base_word, find_entry, p_bigram, p_unigram,
                                       remove_bigram)

SPLIT, MERGE, SPLIT_SUFFIX, MERGE_LEFT, SPLIT_PREFIX, MERGE_RIGHT = 0, 1, 2, 3, 4, 5
ACCEPTED, REJECTED, NOT_PROPOSED = 1, 0, -1


# ---------------------------------------------------------------------------- helpers
@njit(cache=True)
def _logp(st, h, w):
    return np.log(p_bigram(st, h, w, p_unigram(st, w, base_word(st, w))))


@njit(cache=True)
def _remove_measure(st, words, n):
    """Remove a path (last bigram first); return log prod of the predictive probabilities,
    each taken right after its removal (= the chain-rule probability of adding it forward)."""
    h = words[n - 1] if n > 0 else BOS
    remove_bigram(st, h, EOS)
    lp = _logp(st, h, EOS)
    for i in range(n - 1, -1, -1):
        h = words[i - 1] if i > 0 else BOS
        remove_bigram(st, h, words[i])
        lp += _logp(st, h, words[i])
    return lp


@njit(cache=True)
def _add_measure(st, words, n):
    """Add a path; return the sum of log p(w | h) taken before each add."""
    lp = 0.0
    h = BOS
    for i in range(n):
        lp += _logp(st, h, words[i])
        add_bigram(st, h, words[i])
        h = words[i]
    lp += _logp(st, h, EOS)
    add_bigram(st, h, EOS)
    return lp


@njit(cache=True)
def _wlen(st, w):
    return st.w_off[w + 1] - st.w_off[w]


@njit(cache=True)
def _spells_part(st, w, src, lo, hi):
    """Does word w spell units lo:hi of word src?"""
    if _wlen(st, w) != hi - lo:
        return False
    a = st.w_off[w]
    b = st.w_off[src] + lo
    for k in range(hi - lo):
        if st.w_units[a + k] != st.w_units[b + k]:
            return False
    return True


@njit(cache=True)
def _spells_concat(st, w, x, y):
    """Does word w spell x followed by y?"""
    lx, ly = _wlen(st, x), _wlen(st, y)
    if _wlen(st, w) != lx + ly:
        return False
    a = st.w_off[w]
    for k in range(lx):
        if st.w_units[a + k] != st.w_units[st.w_off[x] + k]:
            return False
    for k in range(ly):
        if st.w_units[a + lx + k] != st.w_units[st.w_off[y] + k]:
            return False
    return True


@njit(cache=True)
def _split_options(st, n, s, j, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr, opt1, opt2):
    """Ways to split the token of global segment s (utterance n) after unit j: pairs of global
    segments (opt1[k], opt2[k]) with the same start / end nodes.  Returns their number."""
    s0 = seg_off[n]
    op0 = node_off[n] + n                    # out_ptr of utterance n starts here
    w = seg_word[s]
    L = _wlen(st, w)
    a, b = seg_start[s], seg_end[s]
    k = 0
    for t in range(out_ptr[op0 + a], out_ptr[op0 + a + 1]):
        g1 = s0 + t
        if not _spells_part(st, seg_word[g1], w, 0, j):
            continue
        m = seg_end[g1]
        for t2 in range(out_ptr[op0 + m], out_ptr[op0 + m + 1]):
            g2 = s0 + t2
            if seg_end[g2] == b and _spells_part(st, seg_word[g2], w, j, L):
                if k < len(opt1):
                    opt1[k] = g1
                    opt2[k] = g2
                    k += 1
    return k


@njit(cache=True)
def _merge_segment(st, n, s1, s2, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr):
    """Global segment spanning s1 then s2 and spelling their words' concatenation, or -1."""
    s0 = seg_off[n]
    op0 = node_off[n] + n
    a, b = seg_start[s1], seg_end[s2]
    x, y = seg_word[s1], seg_word[s2]
    for t in range(out_ptr[op0 + a], out_ptr[op0 + a + 1]):
        g = s0 + t
        if seg_end[g] == b and _spells_concat(st, seg_word[g], x, y):
            return g
    return -1


@njit(cache=True)
def _n_split_types(st, act, nact):
    c = 0
    for i in range(nact[0]):
        if _wlen(st, act[i]) >= 2:
            c += 1
    return c


@njit(cache=True)
def _pair_types(st, path_words, path_len, new_words, new_len, use_new, slots):
    """The word-word bigram types with tokens (BOS / EOS excluded), as their sorted hash slots in
    ``slots[:count]``; returns count.  Utterance n contributes its ``new_words`` if ``use_new[n]``
    (a proposal being measured), else its current path.

    These are exactly the level-0 entries with customers, in hash-table order: a level-0
    restaurant's customers are the bigram's tokens.  Reading them off the paths costs O(tokens)
    instead of a scan of the whole hash table (about 1e5 buckets) for every proposal."""
    c = 0
    for n in range(len(path_len)):
        words = new_words[n] if use_new[n] else path_words[n]
        L = new_len[n] if use_new[n] else path_len[n]
        for i in range(L - 1):
            h, w = words[i], words[i + 1]
            if h >= 2 and w >= 2:
                slots[c] = _probe(st, (h << 32) | w)
                c += 1
    if c == 0:
        return 0
    srt = np.sort(slots[:c])
    u = 0
    for i in range(c):
        if i == 0 or srt[i] != srt[i - 1]:
            slots[u] = srt[i]
            u += 1
    return u


@njit(cache=True)
def _pair_of_slot(st, j):
    key = st.hkeys[j]
    return key >> 32, key & 0xFFFFFFFF


@njit(cache=True)
def token_counts(path_words, path_len, V):
    tok = np.zeros(V, np.int64)
    for n in range(len(path_len)):
        for i in range(path_len[n]):
            tok[path_words[n, i]] += 1
    return tok


@njit(cache=True)
def active_types(tok, act, nact):
    """``act[:nact[0]]`` = the word ids >= 2 with tokens, ascending (the order of a scan of tok)."""
    n = 0
    for w in range(2, len(tok)):
        if tok[w] > 0:
            act[n] = w
            n += 1
    nact[0] = n


@njit(cache=True)
def _add_tokens(tok, act, nact, w, d):
    """tok[w] += d, keeping ``act`` (sorted word ids with tokens) in step."""
    old = tok[w]
    tok[w] = old + d
    if w < 2 or (old > 0) == (old + d > 0):
        return
    n = nact[0]
    i = np.searchsorted(act[:n], w)
    if old == 0:                       # a new type: insert w at i
        for q in range(n, i, -1):
            act[q] = act[q - 1]
        act[i] = w
        nact[0] = n + 1
    else:                              # the last token left: remove w (act[i] == w)
        for q in range(i, n - 1):
            act[q] = act[q + 1]
        nact[0] = n - 1


# ---------------------------------------------------------------------------- one move
@njit(cache=True)
def _n_word_types(nact):
    return nact[0]


@njit(cache=True)
def _ends_with(st, w, b, side):
    """Is word b a proper suffix (side 0) / prefix (side 1) of word w?"""
    L, lb = _wlen(st, w), _wlen(st, b)
    if lb >= L:
        return False
    if side == 0:
        return _spells_part(st, b, w, L - lb, L)
    return _spells_part(st, b, w, 0, lb)


@njit(cache=True)
def _has_word(path_words, path_len, n, w):
    for i in range(path_len[n]):
        if path_words[n, i] == w:
            return True
    return False


# ---------------------------------------------------------------------------- acceptance
@njit(cache=True)
def metropolis_accept(log_acc, force):
    """The Metropolis test (a uniform is drawn only when log_acc < 0); ``force`` always accepts."""
    return force or log_acc >= 0.0 or np.random.random() < np.exp(log_acc)


@njit(cache=True)
def commit_paths(aff, n_aff, path_seg, path_words, path_len, new_seg, new_words, new_len):
    """Copy the proposed paths of utterances aff[:n_aff] over the current ones."""
    for q in range(n_aff):
        n = aff[q]
        for i in range(new_len[n]):
            path_seg[n, i] = new_seg[n, i]
            path_words[n, i] = new_words[n, i]
        path_len[n] = new_len[n]


@njit(cache=True)
def _mh(st, aff, n_aff, path_seg, path_words, path_len, new_seg, new_words, new_len, tok, act, nact, slots,
        use_new, log_q, dac, rev_kind, rev_extra, inv_temp, force, info):
    """Accept or reject the proposal new_* of the utterances aff[:n_aff] (module docstring).

    ``log_q`` holds -log q(x -> y); the reverse proposal's log probability is
    ``rev_extra - log(count)`` with count the reverse move's candidates in y: rev_kind 0 =
    bigram types (merge), 1 = splittable types (split), 2 = word types (affix merge).
    """
    # current configuration: remove (measuring), last affected utterance first
    lp_old = 0.0
    for q in range(n_aff - 1, -1, -1):
        n = aff[q]
        lp_old += _remove_measure(st, path_words[n], path_len[n])
    lp_new = 0.0
    for q in range(n_aff):
        n = aff[q]
        lp_new += _add_measure(st, new_words[n], new_len[n])
    for q in range(n_aff):
        n = aff[q]
        for i in range(path_len[n]):
            _add_tokens(tok, act, nact, path_words[n, i], -1)
        for i in range(new_len[n]):
            _add_tokens(tok, act, nact, new_words[n, i], 1)
    if rev_kind == 0:
        for q in range(n_aff):
            use_new[aff[q]] = True
        cnt = _pair_types(st, path_words, path_len, new_words, new_len, use_new, slots)
        for q in range(n_aff):
            use_new[aff[q]] = False
    elif rev_kind == 1:
        cnt = _n_split_types(st, act, nact)
    else:
        cnt = _n_word_types(nact)
    log_q += rev_extra - np.log(max(cnt, 1))
    log_acc = inv_temp * (lp_new - lp_old + dac) + log_q
    info[0] = lp_new - lp_old
    info[1] = dac
    info[2] = log_q
    info[3] = log_acc
    if metropolis_accept(log_acc, force):
        commit_paths(aff, n_aff, path_seg, path_words, path_len, new_seg, new_words, new_len)
        return ACCEPTED
    for q in range(n_aff - 1, -1, -1):
        n = aff[q]
        remove_path(st, new_words[n], new_len[n])
    for q in range(n_aff):
        n = aff[q]
        add_path(st, path_words[n], path_len[n])
        for i in range(path_len[n]):
            _add_tokens(tok, act, nact, path_words[n, i], 1)
        for i in range(new_len[n]):
            _add_tokens(tok, act, nact, new_words[n, i], -1)
    return REJECTED


# ---------------------------------------------------------------------------- the moves
@njit(cache=True)
def _affix_word(st, w, j, side, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr,
                path_seg, path_words, path_len, opt1, opt2):
    """The word id of the suffix (``side`` 0) or prefix (1) of word w cut after unit j, found
    through the segments of w's first token; -1 when that token cannot be cut there."""
    for n in range(len(path_len)):
        if _has_word(path_words, path_len, n, w):
            for i in range(path_len[n]):
                if path_words[n, i] == w:
                    k = _split_options(st, n, path_seg[n, i], j, seg_off, node_off, seg_start, seg_end,
                                       seg_word, out_ptr, opt1, opt2)
                    if k == 0:
                        return -1
                    return seg_word[opt2[0]] if side == 0 else seg_word[opt1[0]]
    return -1


@njit(cache=True)
def _split_move(st, mode, x, y, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
                path_seg, path_words, path_len, tok, act, nact, max_units, inv_temp, force,
                new_seg, new_words, new_len, aff, opt1, opt2, slots, use_new, info):
    """Modes SPLIT, SPLIT_SUFFIX, SPLIT_PREFIX of :func:`type_move` (x = word, y = cut)."""
    N = len(path_len)
    T = path_seg.shape[1]
    n_aff = 0
    log_q = 0.0          # -log q(x -> y) so far
    dac = 0.0
    w = x
    j = y
    L = _wlen(st, w)
    if w < 2 or tok[w] == 0 or L < 2 or j < 1 or j >= L:
        return NOT_PROPOSED
    log_q += np.log(_n_split_types(st, act, nact))
    affix = mode != SPLIT
    side = 0 if mode == SPLIT_SUFFIX else 1
    b = -1               # the affix word (affix modes)
    if affix:
        b = _affix_word(st, w, j, side, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr,
                        path_seg, path_words, path_len, opt1, opt2)
        if b < 2 or tok[b] > 0:
            return NOT_PROPOSED
        # forward probability: sum over the (type, split point) draws that give b
        qsum = 0.0
        for q in range(nact[0]):
            v = act[q]
            if _ends_with(st, v, b, side):
                qsum += 1.0 / (_wlen(st, v) - 1)
        log_q -= np.log(qsum)
    else:
        log_q += np.log(L - 1)
    w1 = -1
    w2 = -1
    for n in range(N):
        has = False
        for i in range(path_len[n]):
            v = path_words[n, i]
            if v == w or (affix and tok[v] > 0 and _ends_with(st, v, b, side)):
                has = True
                break
        if not has:
            continue
        m = 0
        for i in range(path_len[n]):
            s = path_seg[n, i]
            v = path_words[n, i]
            cut = -1
            if affix:
                if _ends_with(st, v, b, side):
                    cut = _wlen(st, v) - _wlen(st, b) if side == 0 else _wlen(st, b)
            elif v == w:
                cut = j
            if cut < 0:
                if m + 1 > T:
                    return NOT_PROPOSED
                new_seg[n, m] = s
                new_words[n, m] = v
                m += 1
                continue
            k = _split_options(st, n, s, cut, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr,
                               opt1, opt2)
            if k == 0 or m + 2 > T:
                return NOT_PROPOSED
            pick = 0 if k == 1 else int(np.random.random() * k)
            g1, g2 = opt1[pick], opt2[pick]
            u1, u2 = seg_word[g1], seg_word[g2]
            if u1 == u2:
                return NOT_PROPOSED
            if affix:
                rest = u1 if side == 0 else u2
                # the remaining part must not carry the affix itself (else no exact inverse)
                if _ends_with(st, rest, b, side) or rest == b:
                    return NOT_PROPOSED
            elif w1 < 0:
                w1, w2 = u1, u2
                # no adjacent (w1, w2) pair may exist (level-0 entry with customers)
                e = find_entry(st, w1, w2)
                if e != EMPTY and st.e_c[e] > 0:
                    return NOT_PROPOSED
            log_q += np.log(k)
            new_seg[n, m] = g1
            new_words[n, m] = u1
            new_seg[n, m + 1] = g2
            new_words[n, m + 1] = u2
            m += 2
            dac += seg_ac[g1] + seg_ac[g2] - seg_ac[s]
        new_len[n] = m
        aff[n_aff] = n
        n_aff += 1
    if n_aff == 0:
        return NOT_PROPOSED
    return _mh(st, aff, n_aff, path_seg, path_words, path_len, new_seg, new_words, new_len, tok,
               act, nact, slots, use_new, log_q, dac, 2 if affix else 0, 0.0, inv_temp, force, info)


@njit(cache=True)
def _merge_move(st, mode, x, y, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
                path_seg, path_words, path_len, tok, act, nact, max_units, inv_temp, force,
                new_seg, new_words, new_len, aff, opt1, opt2, slots, use_new, info):
    """Mode MERGE of :func:`type_move` (x, y = the bigram type)."""
    N = len(path_len)
    n_aff = 0
    log_q = 0.0          # -log q(x -> y) so far
    dac = 0.0
    rev_extra = 0.0
    a = x
    b = y
    if a < 2 or b < 2 or a == b or _wlen(st, a) + _wlen(st, b) > max_units:
        return NOT_PROPOSED
    n_pairs = _pair_types(st, path_words, path_len, new_words, new_len, use_new, slots)
    if n_pairs == 0:
        return NOT_PROPOSED
    log_q += np.log(n_pairs)
    ab = -1
    for n in range(N):
        has = False
        for i in range(path_len[n] - 1):
            if path_words[n, i] == a and path_words[n, i + 1] == b:
                has = True
                break
        if not has:
            continue
        m = 0
        i = 0
        while i < path_len[n]:
            s = path_seg[n, i]
            if i + 1 < path_len[n] and path_words[n, i] == a and path_words[n, i + 1] == b:
                g = _merge_segment(st, n, s, path_seg[n, i + 1], seg_off, node_off, seg_start, seg_end,
                                   seg_word, out_ptr)
                if g < 0:
                    return NOT_PROPOSED
                if ab < 0:
                    ab = seg_word[g]
                    if tok[ab] > 0:
                        return NOT_PROPOSED
                # reverse split of this token: how many intermediate nodes
                k = _split_options(st, n, g, _wlen(st, a), seg_off, node_off, seg_start, seg_end,
                                   seg_word, out_ptr, opt1, opt2)
                rev_extra -= np.log(k)
                new_seg[n, m] = g
                new_words[n, m] = ab
                dac += seg_ac[g] - seg_ac[s] - seg_ac[path_seg[n, i + 1]]
                m += 1
                i += 2
            else:
                new_seg[n, m] = s
                new_words[n, m] = path_words[n, i]
                m += 1
                i += 1
        new_len[n] = m
        aff[n_aff] = n
        n_aff += 1
    if ab < 0:
        return NOT_PROPOSED
    rev_extra -= np.log(_wlen(st, ab) - 1)
    return _mh(st, aff, n_aff, path_seg, path_words, path_len, new_seg, new_words, new_len, tok,
               act, nact, slots, use_new, log_q, dac, 1, rev_extra, inv_temp, force, info)


@njit(cache=True)
def _merge_side_move(st, mode, x, y, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
                     path_seg, path_words, path_len, tok, act, nact, max_units, inv_temp, force,
                     new_seg, new_words, new_len, aff, opt1, opt2, slots, use_new, info):
    """Modes MERGE_LEFT, MERGE_RIGHT of :func:`type_move` (x = the word that joins)."""
    N = len(path_len)
    n_aff = 0
    log_q = 0.0          # -log q(x -> y) so far
    dac = 0.0
    rev_extra = 0.0
    # MERGE_LEFT / MERGE_RIGHT: every token of b joins its neighbour on that side
    b = x
    side = 0 if mode == MERGE_LEFT else 1
    if b < 2 or tok[b] == 0:
        return NOT_PROPOSED
    log_q += np.log(_n_word_types(nact))
    # no other word type with tokens may carry the affix b (else the inverse would cut it too)
    for q in range(nact[0]):
        if _ends_with(st, act[q], b, side):
            return NOT_PROPOSED
    qsum = 0.0           # reverse: sum over the merged types c of 1 / (len(c) - 1)
    for n in range(N):
        if not _has_word(path_words, path_len, n, b):
            continue
        L = path_len[n]
        m = 0
        i = 0
        while i < L:
            s = path_seg[n, i]
            v = path_words[n, i]
            # the pair (i, i + 1) to merge, if any
            pair = (side == 0 and i + 1 < L and path_words[n, i + 1] == b) or \
                   (side == 1 and v == b)
            if v == b and side == 0:
                return NOT_PROPOSED          # a token of b with BOS (or b) on its left
            if pair:
                if side == 1 and (i + 1 >= L or path_words[n, i + 1] == b):
                    return NOT_PROPOSED      # EOS (or b) on its right
                s2 = path_seg[n, i + 1]
                left, right = v, path_words[n, i + 1]
                if _wlen(st, left) + _wlen(st, right) > max_units:
                    return NOT_PROPOSED
                g = _merge_segment(st, n, s, s2, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr)
                if g < 0:
                    return NOT_PROPOSED
                c = seg_word[g]
                if tok[c] > 0:
                    return NOT_PROPOSED
                cut = _wlen(st, left)
                k = _split_options(st, n, g, cut, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr,
                                   opt1, opt2)
                rev_extra -= np.log(k)
                # each new type counted once in qsum: mark by its first occurrence
                first = True
                for q in range(n_aff):
                    if _has_word(new_words, new_len, aff[q], c):
                        first = False
                        break
                for q in range(m):
                    if new_words[n, q] == c:
                        first = False
                if first:
                    qsum += 1.0 / (_wlen(st, c) - 1)
                new_seg[n, m] = g
                new_words[n, m] = c
                dac += seg_ac[g] - seg_ac[s] - seg_ac[s2]
                m += 1
                i += 2
            else:
                new_seg[n, m] = s
                new_words[n, m] = v
                m += 1
                i += 1
        new_len[n] = m
        aff[n_aff] = n
        n_aff += 1
    if n_aff == 0:
        return NOT_PROPOSED
    rev_extra += np.log(qsum)
    return _mh(st, aff, n_aff, path_seg, path_words, path_len, new_seg, new_words, new_len, tok,
               act, nact, slots, use_new, log_q, dac, 1, rev_extra, inv_temp, force, info)


@njit(cache=True)
def type_move(st, mode, x, y, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
              path_seg, path_words, path_len, tok, act, nact, max_units, inv_temp, force,
              new_seg, new_words, new_len, aff, opt1, opt2, slots, use_new, info):
    """One proposal; updates state, paths and token counts ``tok`` in place when accepted.

    mode SPLIT (0): every token of word x becomes its units [:y] + [y:].
    mode MERGE (1): every adjacent pair of the bigram type (x, y) becomes one word.
    mode SPLIT_SUFFIX (2) / SPLIT_PREFIX (4): the suffix / prefix b of word x cut after unit y
    (b must have no tokens) is cut off every word type with tokens that ends / starts with b.
    mode MERGE_LEFT (3) / MERGE_RIGHT (5): every token of word x joins its left / right
    neighbour (their inverses).  With ``force`` a proposable move is always accepted.
    ``new_seg``/``new_words`` [N, T], ``new_len``/``aff`` [N], ``opt1``/``opt2`` (>= out-degree of
    a node) are scratch; ``info`` float64[4] receives (log p new - log p current, acoustic
    change, log Hastings term, log acceptance).  Returns ACCEPTED (1), REJECTED (0) or
    NOT_PROPOSED (-1).
    """
    if mode == SPLIT or mode == SPLIT_SUFFIX or mode == SPLIT_PREFIX:
        return _split_move(st, mode, x, y, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
                           path_seg, path_words, path_len, tok, act, nact, max_units, inv_temp, force,
                           new_seg, new_words, new_len, aff, opt1, opt2, slots, use_new, info)
    if mode == MERGE:
        return _merge_move(st, mode, x, y, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
                           path_seg, path_words, path_len, tok, act, nact, max_units, inv_temp, force,
                           new_seg, new_words, new_len, aff, opt1, opt2, slots, use_new, info)
    return _merge_side_move(st, mode, x, y, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
                            path_seg, path_words, path_len, tok, act, nact, max_units, inv_temp, force,
                            new_seg, new_words, new_len, aff, opt1, opt2, slots, use_new, info)


@njit(cache=True)
def _pick_split_type(st, act, nact):
    c = _n_split_types(st, act, nact)
    if c == 0:
        return -1
    r = int(np.random.random() * c)
    for q in range(nact[0]):
        w = act[q]
        if _wlen(st, w) >= 2:
            if r == 0:
                return w
            r -= 1
    return -1


@njit(cache=True)
def _sweep(st, n_proposals, affix, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
           path_seg, path_words, path_len, max_units, inv_temp, new_seg, new_words, new_len, aff, opt1, opt2,
           slots, use_new, stats):
    tok = token_counts(path_words, path_len, len(st.w_c))
    act, nact = np.empty(len(tok), np.int64), np.zeros(1, np.int64)
    active_types(tok, act, nact)
    info = np.zeros(4)
    accepted = 0
    n_modes = 6 if affix else 2
    for _ in range(n_proposals):
        mode = int(np.random.random() * n_modes)
        if mode == SPLIT or mode == SPLIT_SUFFIX or mode == SPLIT_PREFIX:
            x = _pick_split_type(st, act, nact)
            if x < 0:
                continue
            y = 1 + int(np.random.random() * (_wlen(st, x) - 1))
        elif mode == MERGE:
            c = _pair_types(st, path_words, path_len, new_words, new_len, use_new, slots)
            if c == 0:
                continue
            x, y = _pair_of_slot(st, slots[int(np.random.random() * c)])
        else:
            c = _n_word_types(nact)
            r = int(np.random.random() * c)
            x = act[r] if c > 0 else -1
            y = 0
        res = type_move(st, mode, x, y, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
                        path_seg, path_words, path_len, tok, act, nact, max_units, inv_temp, False,
                        new_seg, new_words, new_len, aff, opt1, opt2, slots, use_new, info)
        stats[mode, res + 1] += 1
        if res == ACCEPTED:
            accepted += 1
    return accepted


def _scratch(corpus, path_seg):
    N, T = path_seg.shape
    n_opt = max(int(np.max(np.diff(corpus.out_ptr))), 1) + 1      # out-degree bounds the options
    return (np.zeros((N, T), np.int64), np.zeros((N, T), np.int64), np.zeros(N, np.int64),
            np.zeros(N, np.int64), np.zeros(n_opt, np.int64), np.zeros(n_opt, np.int64),
            np.zeros(N * T, np.int64), np.zeros(N, np.bool_))


def type_move_sweep(state, corpus, path_seg, path_words, path_len, *, n_proposals: int, max_units: int,
                    inv_temp: float = 1.0, affix: bool = False, stats: np.ndarray | None = None) -> int:
    """``n_proposals`` type-based proposals on one chain; returns the number accepted.

    Each proposal picks a move family uniformly: split / merge, and with ``affix`` also
    split-suffix / merge-left and split-prefix / merge-right.  ``state`` is the chain's
    ``HPYState`` with every utterance's current words added; ``path_seg``/``path_words``/
    ``path_len`` its current paths (updated in place).  ``stats`` (int64[6, 3], optional)
    accumulates [mode, result + 1] (result -1 not proposed, 0 rejected, 1 accepted).
    Randomness: Numba's generator (``pitman_yor.seed_numba``).
    """
    if n_proposals <= 0 or np.all(path_len == 0):
        return 0
    stats = np.zeros((6, 3), np.int64) if stats is None else stats
    c = corpus
    return int(_sweep(state, int(n_proposals), bool(affix), c.seg_off, c.node_off, c.seg_start, c.seg_end,
                      c.seg_word, c.seg_ac, c.out_ptr, path_seg, path_words, path_len, int(max_units),
                      float(inv_temp), *_scratch(c, path_seg), stats))


def apply_move(state, corpus, path_seg, path_words, path_len, mode: int, x: int, y: int = 0, *,
               max_units: int, force: bool = False, inv_temp: float = 1.0,
               info: np.ndarray | None = None) -> int:
    """One given proposal (see :func:`type_move` for ``mode``, ``x``, ``y``).

    With ``force`` it is accepted whenever it can be proposed.  Returns 1 accepted, 0 rejected,
    -1 not proposed; ``info`` (float64[4]) as in :func:`type_move`.  For tests and diagnostics.
    """
    c = corpus
    info = np.zeros(4) if info is None else info
    tok = token_counts(path_words, path_len, len(state.w_c))
    act, nact = np.empty(len(tok), np.int64), np.zeros(1, np.int64)
    active_types(tok, act, nact)
    return int(type_move(state, int(mode), int(x), int(y), c.seg_off, c.node_off, c.seg_start, c.seg_end,
                         c.seg_word, c.seg_ac, c.out_ptr, path_seg, path_words, path_len, tok, act, nact,
                         int(max_units), float(inv_temp), bool(force), *_scratch(c, path_seg), info))


__all__ = ["type_move_sweep", "apply_move", "type_move", "token_counts", "SPLIT", "MERGE", "SPLIT_SUFFIX",
           "MERGE_LEFT", "SPLIT_PREFIX", "MERGE_RIGHT", "ACCEPTED", "REJECTED", "NOT_PROPOSED"]
