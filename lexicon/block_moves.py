"""Type-based block moves over *mixed* sites: ``w`` against ``w1 w2`` wherever either stands.

Why: the split / merge moves of ``type_moves.py`` change every token of a type at once, but a
split ``w -> w1 w2`` is proposed only if no adjacent ``w1 w2`` pair exists yet, and a merge only if
no token of ``w`` exists yet (that is what makes each the exact inverse of the other).  A chain
in a *mixed* state, with ``wamae`` in some utterances and ``wa mae`` in others, or ``hidari``
beside ``hida ri``, can make neither move, and the one-utterance blocks of ``ffbs.py`` move
such a state one utterance at a time against the counts of all the others.  Experiment I's
leftover failures are of this kind (docs/algorithm1.md).  This move resamples all the sites
of one (w, w1, w2) triple jointly, in the spirit of the type-based sampler of Liang, Jordan &
Klein (2010, "Type-Based MCMC", NAACL), with a sequential proposal in the manner of Dahl's
sequentially-allocated split-merge (2003) corrected by Metropolis-Hastings.

**The triple.** Pick a token uniformly among the corpus's T tokens; with probability 1/2 cut it
after a uniformly drawn unit j (w = the token's word, w1 / w2 its two parts), with probability
1/2 join it with the next token of its utterance (w1, w2 = the two words, w = their
concatenation).  A triple (w, j) is reached with probability

    q_sel(w, j | x) = 1 / (2 T) * ( n_w / (len(w) - 1) + n_pair ),

n_w the tokens of w and n_pair the adjacent (w1, w2) pairs of state x.  w1 = w2 is not proposed.

**The sites** are the tokens of w that can be cut into w1 w2 in their own lattice (segments
a -> m spelling w1 and m -> b spelling w2 for the token's a -> b), and the adjacent w1 w2 pairs
whose lattice has the segment a -> b spelling w.  Each site has the same options in both forms:
the merged segment and the split through each intermediate node m.  The sites of x and of any
state the move can reach are the same spans, so the move is reversible.

**The proposal.** The affected utterances' words are removed, and the utterances are added back
in order, word by word, with the chain rule of the HPY bigram (the same one-sample estimate of
the collapsed probability as ``type_moves.py``).  At each site the form is drawn from

    merged:     exp(ac(w) + log p(w | h))
    split at m: exp(ac(w1) + ac(w2) + log p(w1 | h) + log p(w2 | w1)),

h the previous word as added so far, the bigram probabilities given the words added so far
(p(w2 | w1) without the w1 of this site).  q(y | x) is the product of these choice
probabilities; q(x | y) is the same product along x's forms, measured by adding x back the
same way (pass A) before y is drawn (pass B).  The acceptance ratio is

    [p(y) / p(x)]^(1/T_anneal) * q(x | y) / q(y | x) * q_sel(w, j | y) / q_sel(w, j | x),

with p(.) the chain-rule LM probability times the acoustic scores of the words' segments.
Draws come from Numba's generator (``pitman_yor.seed_numba``), so runs are reproducible; with
``SegmenterSettings.block_moves = 0`` (the default) nothing here runs and no draw changes.

Example::

    >>> from rescam.lexicon.segmenter import Segmenter, SegmenterSettings
    >>> seg = Segmenter(("wa", "ma", "e"), SegmenterSettings(sweeps=3, block_moves=5), n_chains=1, seed=0)
    >>> seg.set_text([("wa", "ma", "e")] * 3)
    >>> _ = seg.run()
    >>> [len(utterance) >= 1 for utterance in seg.lists().words[0]]
    [True, True, True]
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rescam.lexicon.ffbs import _sample_log, add_path, remove_path
from rescam.lexicon.pitman_yor import BOS, EOS, add_bigram
from rescam.lexicon.type_moves import ACCEPTED, NOT_PROPOSED, REJECTED, _logp, _merge_segment, _spells_concat, \
    _spells_part, _split_options, _wlen, commit_paths, metropolis_accept

MERGED_SITE, PAIR_SITE = 0, 1     # a site's form in the current state: one token of w, or w1 w2


# ---------------------------------------------------------------------------- the triple
@njit(cache=True)
def _halves_equal(st, w, j):
    L = _wlen(st, w)
    if 2 * j != L:
        return False
    a = st.w_off[w]
    for k in range(j):
        if st.w_units[a + k] != st.w_units[a + j + k]:
            return False
    return True


@njit(cache=True)
def _is_pair(st, path_words, n, i, w, j):
    """Do tokens i, i + 1 of utterance n spell w's units [:j] and [j:]?"""
    L = _wlen(st, w)
    return _spells_part(st, path_words[n, i], w, 0, j) and _spells_part(st, path_words[n, i + 1], w, j, L)


@njit(cache=True)
def counts(st, path_words, path_len, w, j):
    """(T, n_w, n_pair) of the state: tokens, tokens of w, adjacent pairs spelling w cut at j."""
    T = 0
    n_w = 0
    n_pair = 0
    for n in range(len(path_len)):
        L = path_len[n]
        T += L
        for i in range(L):
            if path_words[n, i] == w:
                n_w += 1
            elif i + 1 < L and _is_pair(st, path_words, n, i, w, j):
                n_pair += 1
    return T, n_w, n_pair


@njit(cache=True)
def log_select(T, n_w, n_pair, L):
    """log q_sel(w, j | state) of the module docstring."""
    return np.log(n_w / (L - 1.0) + n_pair) - np.log(2.0 * T)


@njit(cache=True)
def _concat_word(st, x, y, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr, path_seg, path_words,
                 path_len):
    """Id of the word spelling x then y: a token of it, or the spanning segment of an x y pair;
    -1 if neither exists (then no site can exist either)."""
    N = len(path_len)
    for n in range(N):
        for i in range(path_len[n]):
            if _spells_concat(st, path_words[n, i], x, y):
                return path_words[n, i]
    for n in range(N):
        for i in range(path_len[n] - 1):
            if path_words[n, i] == x and path_words[n, i + 1] == y:
                g = _merge_segment(st, n, path_seg[n, i], path_seg[n, i + 1], seg_off, node_off, seg_start,
                                   seg_end, seg_word, out_ptr)
                if g >= 0:
                    return seg_word[g]
    return -1


# ---------------------------------------------------------------------------- the sites
@njit(cache=True)
def find_sites(st, w, j, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr, path_seg, path_words,
               path_len, site_utt, site_pos, site_kind, site_seg, opt1, opt2):
    """Fill the sites of (w, j) in utterance then position order; return their number.

    ``site_seg`` is the merged segment (a -> b spelling w) of each site."""
    k = 0
    for n in range(len(path_len)):
        i = 0
        while i < path_len[n]:
            if path_words[n, i] == w:
                if _split_options(st, n, path_seg[n, i], j, seg_off, node_off, seg_start, seg_end, seg_word,
                                  out_ptr, opt1, opt2) > 0:
                    site_utt[k], site_pos[k], site_kind[k], site_seg[k] = n, i, MERGED_SITE, path_seg[n, i]
                    k += 1
                i += 1
                continue
            if i + 1 < path_len[n] and _is_pair(st, path_words, n, i, w, j):
                g = _merge_segment(st, n, path_seg[n, i], path_seg[n, i + 1], seg_off, node_off, seg_start,
                                   seg_end, seg_word, out_ptr)
                if g >= 0:
                    site_utt[k], site_pos[k], site_kind[k], site_seg[k] = n, i, PAIR_SITE, g
                    k += 1
                    i += 2
                    continue
            i += 1
    return k


# ---------------------------------------------------------------------------- one pass
@njit(cache=True)
def _add_word(st, h, u, lp):
    lp += _logp(st, h, u)
    add_bigram(st, h, u)
    return lp


@njit(cache=True)
def _pass(st, forced, n_sites, site_utt, site_pos, site_kind, site_seg, j, seg_off, node_off, seg_start,
          seg_end, seg_word, seg_ac, out_ptr, path_seg, path_words, path_len, new_seg, new_words, new_len,
          opt1, opt2, wts, inv_temp, out):
    """Add the affected utterances back (module docstring): along the current forms (``forced``,
    pass A) or drawing each site's form (pass B, written to new_*).  out = (chain-rule log p,
    log q of the forms taken, acoustic score of the sites' segments, sites taken split)."""
    lp = 0.0
    lq = 0.0
    ac = 0.0
    n_split = 0
    q = 0
    while q < n_sites:
        n = site_utt[q]
        h = BOS
        m = 0
        i = 0
        while i < path_len[n]:
            if q < n_sites and site_utt[q] == n and site_pos[q] == i:
                g = site_seg[q]
                w = seg_word[g]
                k = _split_options(st, n, g, j, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr,
                                   opt1, opt2)
                wts[0] = inv_temp * (seg_ac[g] + _logp(st, h, w))
                for r in range(k):
                    u1, u2 = seg_word[opt1[r]], seg_word[opt2[r]]
                    wts[r + 1] = inv_temp * (seg_ac[opt1[r]] + seg_ac[opt2[r]] + _logp(st, h, u1) + _logp(st, u1, u2))
                if forced:
                    c = 0
                    if site_kind[q] == PAIR_SITE:
                        for r in range(k):
                            if opt1[r] == path_seg[n, i] and opt2[r] == path_seg[n, i + 1]:
                                c = r + 1
                else:
                    c = _sample_log(wts, k + 1)
                mx = wts[0]
                for r in range(1, k + 1):
                    mx = max(mx, wts[r])
                tot = 0.0
                for r in range(k + 1):
                    tot += np.exp(wts[r] - mx)
                lq += wts[c] - mx - np.log(tot)
                if c == 0:
                    lp = _add_word(st, h, w, lp)
                    ac += seg_ac[g]
                    new_seg[n, m], new_words[n, m] = g, w
                    h = w
                    m += 1
                else:
                    g1, g2 = opt1[c - 1], opt2[c - 1]
                    u1, u2 = seg_word[g1], seg_word[g2]
                    lp = _add_word(st, h, u1, lp)
                    lp = _add_word(st, u1, u2, lp)
                    ac += seg_ac[g1] + seg_ac[g2]
                    new_seg[n, m], new_words[n, m] = g1, u1
                    new_seg[n, m + 1], new_words[n, m + 1] = g2, u2
                    h = u2
                    m += 2
                    n_split += 1
                i += 1 if site_kind[q] == MERGED_SITE else 2
                q += 1
                continue
            u = path_words[n, i]
            lp = _add_word(st, h, u, lp)
            new_seg[n, m], new_words[n, m] = path_seg[n, i], u
            h = u
            m += 1
            i += 1
        lp = _add_word(st, h, EOS, lp)
        new_len[n] = m
    out[0], out[1], out[2], out[3] = lp, lq, ac, n_split


@njit(cache=True)
def _remove_utterances(st, site_utt, n_sites, words, lens):
    """Remove the words of every affected utterance, last first."""
    q = n_sites - 1
    while q >= 0:
        n = site_utt[q]
        remove_path(st, words[n], lens[n])
        while q >= 0 and site_utt[q] == n:
            q -= 1


@njit(cache=True)
def _add_utterances(st, site_utt, n_sites, words, lens):
    q = 0
    while q < n_sites:
        n = site_utt[q]
        add_path(st, words[n], lens[n])
        while q < n_sites and site_utt[q] == n:
            q += 1


# ---------------------------------------------------------------------------- one move
@njit(cache=True)
def block_move(st, w, j, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr, path_seg,
               path_words, path_len, inv_temp, force, new_seg, new_words, new_len, site_utt, site_pos,
               site_kind, site_seg, opt1, opt2, wts, info):
    """Resample every site of word w cut after unit j.  Returns ACCEPTED, REJECTED or NOT_PROPOSED.

    ``force`` accepts any proposable move (tests).  ``info`` float64[6] receives (log p y - log
    p x, acoustic change, log q(x | y) - log q(y | x), log q_sel ratio, log acceptance, sites).
    """
    L = _wlen(st, w)
    if w < 2 or L < 2 or j < 1 or j >= L or _halves_equal(st, w, j):
        return NOT_PROPOSED
    n_sites = find_sites(st, w, j, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr, path_seg,
                         path_words, path_len, site_utt, site_pos, site_kind, site_seg, opt1, opt2)
    if n_sites == 0:
        return NOT_PROPOSED
    T_cols = path_seg.shape[1]
    extra = 0                        # room for every site split in its utterance
    for q in range(n_sites):
        extra += 1 if site_kind[q] == MERGED_SITE else 0
        if q + 1 == n_sites or site_utt[q + 1] != site_utt[q]:
            if path_len[site_utt[q]] + extra > T_cols:
                return NOT_PROPOSED
            extra = 0
    T_x, n_w_x, n_pair_x = counts(st, path_words, path_len, w, j)
    split_x = 0
    for q in range(n_sites):
        split_x += site_kind[q]
    out = np.zeros(4)
    _remove_utterances(st, site_utt, n_sites, path_words, path_len)
    _pass(st, True, n_sites, site_utt, site_pos, site_kind, site_seg, j, seg_off, node_off, seg_start, seg_end,
          seg_word, seg_ac, out_ptr, path_seg, path_words, path_len, new_seg, new_words, new_len, opt1, opt2,
          wts, inv_temp, out)
    lp_x, lq_rev, ac_x = out[0], out[1], out[2]
    _remove_utterances(st, site_utt, n_sites, path_words, path_len)
    _pass(st, False, n_sites, site_utt, site_pos, site_kind, site_seg, j, seg_off, node_off, seg_start, seg_end,
          seg_word, seg_ac, out_ptr, path_seg, path_words, path_len, new_seg, new_words, new_len, opt1, opt2,
          wts, inv_temp, out)
    lp_y, lq_fwd, ac_y, split_y = out[0], out[1], out[2], int(out[3])
    T_y = T_x + split_y - split_x
    n_w_y = n_w_x - (n_sites - split_x) + (n_sites - split_y)
    n_pair_y = n_pair_x - split_x + split_y
    l_sel = log_select(T_y, n_w_y, n_pair_y, L) - log_select(T_x, n_w_x, n_pair_x, L)
    log_acc = inv_temp * (lp_y - lp_x + ac_y - ac_x) + lq_rev - lq_fwd + l_sel
    info[0], info[1], info[2], info[3], info[4], info[5] = lp_y - lp_x, ac_y - ac_x, lq_rev - lq_fwd, l_sel, \
        log_acc, n_sites
    if metropolis_accept(log_acc, force):
        # site_utt repeats an utterance once per site: copying it again changes nothing
        commit_paths(site_utt, n_sites, path_seg, path_words, path_len, new_seg, new_words, new_len)
        return ACCEPTED
    _remove_utterances(st, site_utt, n_sites, new_words, new_len)
    _add_utterances(st, site_utt, n_sites, path_words, path_len)
    return REJECTED


@njit(cache=True)
def _pick(st, max_units, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr, path_seg, path_words,
          path_len, choice):
    """Draw the triple as the module docstring says; choice = (w, j), w = -1 if none."""
    choice[0] = -1
    T = 0
    for n in range(len(path_len)):
        T += path_len[n]
    r = int(np.random.random() * T)
    cut = np.random.random() < 0.5
    n = 0
    while r >= path_len[n]:
        r -= path_len[n]
        n += 1
    v = path_words[n, r]
    if cut:
        L = _wlen(st, v)
        if L < 2:
            return
        choice[0], choice[1] = v, 1 + int(np.random.random() * (L - 1))
        return
    if r + 1 >= path_len[n]:
        return
    v2 = path_words[n, r + 1]
    if v2 == v or _wlen(st, v) + _wlen(st, v2) > max_units:
        return
    choice[0] = _concat_word(st, v, v2, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr, path_seg,
                             path_words, path_len)
    choice[1] = _wlen(st, v)


@njit(cache=True)
def _sweep(st, n_proposals, max_units, seg_off, node_off, seg_start, seg_end, seg_word, seg_ac, out_ptr,
           path_seg, path_words, path_len, inv_temp, new_seg, new_words, new_len, site_utt, site_pos, site_kind,
           site_seg, opt1, opt2, wts, stats):
    choice = np.zeros(2, np.int64)
    info = np.zeros(6)
    accepted = 0
    for _ in range(n_proposals):
        _pick(st, max_units, seg_off, node_off, seg_start, seg_end, seg_word, out_ptr, path_seg, path_words,
              path_len, choice)
        res = NOT_PROPOSED
        if choice[0] >= 0:
            res = block_move(st, choice[0], choice[1], seg_off, node_off, seg_start, seg_end, seg_word, seg_ac,
                             out_ptr, path_seg, path_words, path_len, inv_temp, False, new_seg, new_words, new_len,
                             site_utt, site_pos, site_kind, site_seg, opt1, opt2, wts, info)
        stats[res + 1] += 1
        if res == ACCEPTED:
            accepted += 1
    return accepted


def _scratch(corpus, path_seg):
    N, T = path_seg.shape
    n_opt = max(int(np.max(np.diff(corpus.out_ptr))), 1) + 1      # out-degree bounds the options
    sites = N * T
    return (np.zeros((N, T), np.int64), np.zeros((N, T), np.int64), np.zeros(N, np.int64),
            np.zeros(sites, np.int64), np.zeros(sites, np.int64), np.zeros(sites, np.int64),
            np.zeros(sites, np.int64), np.zeros(n_opt, np.int64), np.zeros(n_opt, np.int64), np.zeros(n_opt + 1))


def block_move_sweep(state, corpus, path_seg, path_words, path_len, *, n_proposals: int, max_units: int,
                     inv_temp: float = 1.0, stats: np.ndarray | None = None) -> int:
    """``n_proposals`` block moves on one chain; returns the number accepted.

    ``state`` is the chain's ``HPYState`` with every utterance's current words added;
    ``path_seg``/``path_words``/``path_len`` its paths (updated in place).  ``stats`` (int64[3],
    optional) accumulates [not proposed, rejected, accepted].
    """
    if n_proposals <= 0 or np.all(path_len == 0):
        return 0
    stats = np.zeros(3, np.int64) if stats is None else stats
    c = corpus
    return int(_sweep(state, int(n_proposals), int(max_units), c.seg_off, c.node_off, c.seg_start, c.seg_end,
                      c.seg_word, c.seg_ac, c.out_ptr, path_seg, path_words, path_len, float(inv_temp),
                      *_scratch(c, path_seg), stats))


def apply_block_move(state, corpus, path_seg, path_words, path_len, w: int, j: int, *, force: bool = False,
                     inv_temp: float = 1.0, info: np.ndarray | None = None) -> int:
    """One given block move (word ``w`` cut after unit ``j``); for tests and diagnostics.

    Returns 1 accepted, 0 rejected, -1 not proposed; ``info`` (float64[6]) as in :func:`block_move`."""
    c = corpus
    info = np.zeros(6) if info is None else info
    return int(block_move(state, int(w), int(j), c.seg_off, c.node_off, c.seg_start, c.seg_end, c.seg_word,
                          c.seg_ac, c.out_ptr, path_seg, path_words, path_len, float(inv_temp), bool(force),
                          *_scratch(c, path_seg), info))


__all__ = ["block_move_sweep", "apply_block_move", "block_move", "find_sites", "counts", "log_select",
           "MERGED_SITE", "PAIR_SITE"]
