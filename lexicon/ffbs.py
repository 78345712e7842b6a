"""Blocked Gibbs sweep: forward filtering - backward sampling of each utterance's path and words.

For one utterance the candidate words are the *segments* of its lattice (``segments.py``): a
segment ``s`` spans nodes ``start[s] -> end[s]`` of the topologically numbered lattice, spells
word ``word[s]`` and carries the log-summed acoustic score ``ac[s]`` of the lattice paths that
spell it.  With the utterance's own counts removed from the language model, the conditional
distribution of (path, segmentation) is

    p(s_1 .. s_m) ∝ prod_i exp(ac[s_i]) p(w(s_i) | w(s_{i-1})) * p(EOS | w(s_m)),

and the forward variable of a segment is

    alpha[s] = ac[s] + log sum_{s' ending at start[s]} exp(alpha[s']) p(w(s) | w(s')),

computed with an exact log-add (max shift, then a sum of exponentials).  latticelm's own
forward pass takes a max here, which samples from a different distribution; the two-path test
in ``tests/test_segmentation.py`` tells the two apart.  Backward sampling draws the last
segment in proportion to ``alpha[s] p(EOS | w(s))`` and each predecessor in proportion to
``alpha[s'] p(w(s) | w(s'))``.  ``inv_temp < 1`` flattens the target (annealing).

As in NPYLM (Mochihashi et al. 2009) and latticelm, the words inside the utterance being
sampled do not see each other's counts during the forward pass.

A sweep fills the unigram probabilities ``p1`` of an utterance's segments with
:func:`unigram_probs`, which memoises the spelling model per unit pair and gives the same values
as :func:`forward`'s per-segment loop, bit for bit (so the same draws), in about half the time.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rescam.lexicon.pitman_yor import (BOS, EMPTY, EOS, add_bigram, base_word, find_entry, log_poisson, p_bigram,
                                       p_unigram, p_unit, remove_bigram)


@njit(cache=True)
def _sample_log(weights, n):
    """Index drawn in proportion to exp(weights[:n])."""
    m = weights[0]
    for i in range(1, n):
        if weights[i] > m:
            m = weights[i]
    tot = 0.0
    for i in range(n):
        tot += np.exp(weights[i] - m)
    r = np.random.random() * tot
    for i in range(n):
        r -= np.exp(weights[i] - m)
        if r < 0.0:
            return i
    return n - 1


@njit(cache=True, inline="always")
def _bigram_parts(st, h):
    """p(w | h) = (A_hw + B_h p1(w)) with A_hw = (c_hw - d t_hw) / (theta + c_h): returns
    (B_h, 1 / (theta + c_h))."""
    den = st.theta[0] + st.ctx_c[h]
    return (st.theta[0] + st.d[0] * st.ctx_t[h]) / den, 1.0 / den


@njit(cache=True, inline="always")
def _a_raw(st, h, w):
    """c_hw - d t_hw, or 0 when the bigram has no customers (no hash probe needed then)."""
    if st.ctx_c[h] == 0 or st.w_c[w] == 0:
        return 0.0
    e = find_entry(st, h, w)
    if e == EMPTY:
        return 0.0
    return st.e_c[e] - st.d[0] * st.e_t[e]


def unit_memo(st):
    """Scratch for :func:`unigram_probs`: (memo of p(u | prev) [(U + 1) * U], its stamps with the
    current stamp in the last slot, Poisson length terms [8])."""
    U = len(st.u_c)
    return np.empty((U + 1) * U), np.zeros((U + 1) * U + 1, np.int64), np.empty(8)


@njit(cache=True)
def unigram_probs(st, seg_word, p1, memo, stamp, pois):
    """p1[s] = p(w_s) of every segment's word, equal bit for bit to
    ``p_unigram(st, w, base_word(st, w))``.

    The spelling model G0 is ~3/4 of a forward pass when computed per segment: an utterance has
    ~1,200 segments, nearly all of distinct words, but they are spelled from few unit pairs.
    Within one utterance the counts are fixed, so p(u | prev) is computed once per pair (memo
    entries stamped with the call) and the Poisson length term once per length; the products
    are taken in the order ``base_word`` takes them, so the values are identical.
    """
    U = len(st.u_c)
    stamp[-1] += 1
    cur = stamp[-1]
    g = 1.0 - st.length[1]
    for k in range(len(pois)):
        pois[k] = g * np.exp(log_poisson(k, st.length[0]))
    for s in range(len(seg_word)):
        w = seg_word[s]
        if w == EOS:
            p1[s] = p_unigram(st, w, base_word(st, w))
            continue
        a, b = st.w_off[w], st.w_off[w + 1]
        k = b - a - 1
        g0 = pois[k] if k < len(pois) else g * np.exp(log_poisson(k, st.length[0]))
        prev = U
        for j in range(a, b):
            u = st.w_units[j]
            i = prev * U + u
            if stamp[i] != cur:
                memo[i] = p_unit(st, prev, u)
                stamp[i] = cur
            g0 *= memo[i]
            prev = u
        p1[s] = p_unigram(st, w, g0)


@njit(cache=True)
def forward(st, n_nodes, seg_start, seg_word, seg_ac, out_ptr, in_ptr, in_idx, inv_temp, alpha, p1):
    """Fill alpha[s] for the utterance's segments (indices local to the utterance); return log Z.

    ``out_ptr[u]:out_ptr[u+1]`` are the segments starting at node u (segments are sorted by
    start), ``in_idx[in_ptr[v]:in_ptr[v+1]]`` those ending at v.  ``p1[s]`` receives the
    unigram probability of segment s's word (reused by the backward pass).
    """
    for s in range(len(seg_word)):
        w = seg_word[s]
        p1[s] = p_unigram(st, w, base_word(st, w))
    return forward_given_p1(st, n_nodes, seg_word, seg_ac, out_ptr, in_ptr, in_idx, inv_temp, alpha, p1)


@njit(cache=True)
def forward_given_p1(st, n_nodes, seg_word, seg_ac, out_ptr, in_ptr, in_idx, inv_temp, alpha, p1):
    """:func:`forward` with ``p1`` already filled.  The bigram probability is split as
    A_hw + B_h p1(w) (Pitman-Yor predictive) so that the B part is summed once per node and only
    contexts with customers need a count look-up.
    """
    max_in = 1
    for v in range(n_nodes):
        if in_ptr[v + 1] - in_ptr[v] > max_in:
            max_in = in_ptr[v + 1] - in_ptr[v]
    max_out = 1
    for v in range(n_nodes):
        if out_ptr[v + 1] - out_ptr[v] > max_out:
            max_out = out_ptr[v + 1] - out_ptr[v]
    ew = np.empty(max_in)          # sum of exp(alpha_j - m) / (theta + c_h) per active context h
    eh = np.empty(max_in, np.int64)
    cw = np.empty(max_out, np.int64)   # per node: words whose A part is computed, and its value
    ca = np.empty(max_out)
    for u in range(n_nodes - 1):
        a, b = in_ptr[u], in_ptr[u + 1]
        if u == 0:
            m = 0.0
            n_act = 1
            bsum, inv = _bigram_parts(st, BOS)
            ew[0] = inv
            eh[0] = BOS
        else:
            m = -np.inf
            for k in range(a, b):
                if alpha[in_idx[k]] > m:
                    m = alpha[in_idx[k]]
            if m == -np.inf:                 # no segment reaches u (e.g. the beam dropped them)
                for s in range(out_ptr[u], out_ptr[u + 1]):
                    alpha[s] = -np.inf
                continue
            bsum = 0.0
            n_act = 0
            for k in range(a, b):
                j = in_idx[k]
                h = seg_word[j]
                e = np.exp(alpha[j] - m)
                bh, inv = _bigram_parts(st, h)
                bsum += e * bh
                if st.ctx_c[h] > 0:          # contexts with customers, merged by word
                    i = 0
                    while i < n_act and eh[i] != h:
                        i += 1
                    if i == n_act:
                        ew[i] = 0.0
                        eh[i] = h
                        n_act += 1
                    ew[i] += e * inv
        n_cache = 0
        for s in range(out_ptr[u], out_ptr[u + 1]):
            w = seg_word[s]
            if inv_temp == 1.0:
                acc = p1[s] * bsum
                if st.w_c[w] > 0 and n_act > 0:
                    # the A part depends on w only: segments of one word to several end nodes share it
                    i = 0
                    while i < n_cache and cw[i] != w:
                        i += 1
                    if i == n_cache:
                        a_sum = 0.0
                        for r in range(n_act):
                            a_sum += ew[r] * _a_raw(st, eh[r], w)
                        cw[i] = w
                        ca[i] = a_sum
                        n_cache += 1
                    acc += ca[i]
            else:                        # annealing: every pair's probability is tempered
                acc = 0.0
                if u == 0:
                    acc = p_bigram(st, BOS, w, p1[s]) ** inv_temp
                else:
                    for k in range(a, b):
                        j = in_idx[k]
                        acc += np.exp(alpha[j] - m) * p_bigram(st, seg_word[j], w, p1[s]) ** inv_temp
            alpha[s] = inv_temp * seg_ac[s] + m + np.log(acc)
    # end node
    p_eos = p_unigram(st, EOS, base_word(st, EOS))
    v = n_nodes - 1
    m = -np.inf
    for k in range(in_ptr[v], in_ptr[v + 1]):
        if alpha[in_idx[k]] > m:
            m = alpha[in_idx[k]]
    acc = 0.0
    for k in range(in_ptr[v], in_ptr[v + 1]):
        j = in_idx[k]
        acc += np.exp(alpha[j] - m + inv_temp * np.log(p_bigram(st, seg_word[j], EOS, p_eos)))
    return m + np.log(acc)


@njit(cache=True)
def backward_sample(st, n_nodes, seg_start, seg_word, in_ptr, in_idx, inv_temp, alpha, p1, out_segs, weights):
    """Draw a path by backward sampling; write its segments (first to last) to out_segs.

    Returns the number of segments.  ``weights`` is scratch of at least max in-degree length.
    """
    v = n_nodes - 1
    a, b = in_ptr[v], in_ptr[v + 1]
    p_eos = p_unigram(st, EOS, base_word(st, EOS))
    for k in range(a, b):
        j = in_idx[k]
        weights[k - a] = alpha[j] + inv_temp * np.log(p_bigram(st, seg_word[j], EOS, p_eos))
    cur = in_idx[a + _sample_log(weights, b - a)]
    n = 0
    out_segs[n] = cur
    n += 1
    while seg_start[cur] != 0:
        u = seg_start[cur]
        a, b = in_ptr[u], in_ptr[u + 1]
        w = seg_word[cur]
        for k in range(a, b):
            j = in_idx[k]
            weights[k - a] = alpha[j] + inv_temp * np.log(p_bigram(st, seg_word[j], w, p1[cur]))
        cur = in_idx[a + _sample_log(weights, b - a)]
        out_segs[n] = cur
        n += 1
    # reverse into path order
    for i in range(n // 2):
        t = out_segs[i]
        out_segs[i] = out_segs[n - 1 - i]
        out_segs[n - 1 - i] = t
    return n


@njit(cache=True)
def remove_path(st, words, n):
    h = BOS
    for i in range(n):
        remove_bigram(st, h, words[i])
        h = words[i]
    remove_bigram(st, h, EOS)


@njit(cache=True)
def add_path(st, words, n):
    h = BOS
    for i in range(n):
        add_bigram(st, h, words[i])
        h = words[i]
    add_bigram(st, h, EOS)


@njit(cache=True)
def sweep(st, order, n_nodes, seg_off, node_off, seg_start, seg_word, seg_ac, out_ptr, in_ptr, in_idx,
          path_seg, path_words, path_len, inv_temp, scratch_alpha, scratch_p1, scratch_w, memo, stamp, pois):
    """One blocked-Gibbs sweep over the utterances in ``order``; returns the summed log Z.

    Per utterance n: remove its current words (``path_len[n] = 0`` means none yet), run the
    forward pass, sample a path, add its words back.  ``path_seg`` stores the chosen segments'
    global indices, ``path_words`` their word ids.  ``memo, stamp, pois`` come from :func:`unit_memo`.
    """
    total = 0.0
    for n in order:
        if path_len[n] > 0:
            remove_path(st, path_words[n], path_len[n])
        s0, s1 = seg_off[n], seg_off[n + 1]
        v0, v1 = node_off[n], node_off[n + 1]
        nn = n_nodes[n]
        # in_ptr / out_ptr of utterance n hold n_nodes + 1 entries starting at v0 + n
        op = out_ptr[v0 + n: v1 + n + 1]
        ip = in_ptr[v0 + n: v1 + n + 1]
        alpha = scratch_alpha[: s1 - s0]
        p1 = scratch_p1[: s1 - s0]
        unigram_probs(st, seg_word[s0:s1], p1, memo, stamp, pois)
        total += forward_given_p1(st, nn, seg_word[s0:s1], seg_ac[s0:s1], op, ip, in_idx[s0:s1], inv_temp, alpha, p1)
        m = backward_sample(st, nn, seg_start[s0:s1], seg_word[s0:s1], ip, in_idx[s0:s1], inv_temp,
                            alpha, p1, path_seg[n], scratch_w)
        for i in range(m):
            path_words[n, i] = seg_word[s0 + path_seg[n, i]]
            path_seg[n, i] += s0
        path_len[n] = m
        add_path(st, path_words[n], m)
    return total
