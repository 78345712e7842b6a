"""Hierarchical Pitman-Yor language model of words over spelled units (Neubig et al. 2012, ref. [20]).

Four Chinese-restaurant levels, each a Pitman-Yor process with discount ``d`` and strength
``theta`` (Teh 2006):

====  ===========================  =====================================================
lvl   restaurant                    base measure of a new table
====  ===========================  =====================================================
0     word bigram  p(w | h)         level 1
1     word unigram p(w)             G0(w): spelling model, below
2     unit bigram  p(u | u')        level 3
3     unit unigram p(u)             uniform over the U units
====  ===========================  =====================================================

``G0(w) = (1 - g_eos) * Poisson(k - 1; lam) * prod_i p(u_i | u_{i-1})`` for a word of ``k``
units (``u_0`` = the word-boundary context), ``G0(EOS) = g_eos``: a proper distribution over
unit strings with an explicit length prior, so long words are not penalised by the spelling
model alone (the failure of single-phoneme over-segmentation).  ``lam`` has a conjugate
Gamma prior and is resampled with ``d`` and ``theta``.

Seating is exact: every table keeps its size in a shared pool (linked lists per restaurant
entry), customers are removed from a table chosen in proportion to its size, and a table that
opens (closes) sends a customer to (removes one from) the parent restaurant.  Everything is
plain arrays in a NamedTuple so Numba-compiled functions update the state in place.

Word ids: 0 is BOS (context only), 1 is EOS (dish only), ids >= 2 are words whose units are
``units[off[w]:off[w+1]]``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

BOS, EOS = 0, 1
EMPTY = -1
N_LEVELS = 4


class HPYState(NamedTuple):
    """All counts of one chain (mutable arrays; shapes grow between sweeps via :func:`grow`)."""

    # table pool shared by all restaurants
    tab_size: np.ndarray        # int64[P]
    tab_next: np.ndarray        # int64[P]: next table of the same entry, or EMPTY
    free: np.ndarray            # int64[P]: stack of free table ids
    n_free: np.ndarray          # int64[1]
    # level 0: (h, w) entries by open addressing
    hkeys: np.ndarray           # int64[H]: key h << 32 | w, or EMPTY
    hslot: np.ndarray           # int64[H]: entry id of the key
    n_entries: np.ndarray       # int64[1]
    e_c: np.ndarray             # int64[E]: customers of entry
    e_t: np.ndarray             # int64[E]: tables of entry
    e_head: np.ndarray          # int64[E]: first table
    e_ctx: np.ndarray           # int64[E]: the context h (for hyperparameter sampling)
    ctx_c: np.ndarray           # int64[V]: customers in context h
    ctx_t: np.ndarray           # int64[V]: tables in context h
    # level 1: word unigram, dense by word id
    w_c: np.ndarray             # int64[V]
    w_t: np.ndarray             # int64[V]
    w_head: np.ndarray          # int64[V]
    tot1: np.ndarray            # int64[2]: customers, tables
    # level 2: unit bigram, dense [(U + 1) * U]; context U is the word boundary
    b_c: np.ndarray
    b_t: np.ndarray
    b_head: np.ndarray
    bctx_c: np.ndarray          # int64[U + 1]
    bctx_t: np.ndarray
    # level 3: unit unigram
    u_c: np.ndarray             # int64[U]
    u_t: np.ndarray
    u_head: np.ndarray
    tot3: np.ndarray            # int64[2]
    # spelling of words
    w_off: np.ndarray           # int64[V + 1]
    w_units: np.ndarray         # int64[total units]
    # hyperparameters: d[4], theta[4], [lam, g_eos]
    d: np.ndarray
    theta: np.ndarray
    length: np.ndarray          # float64[2]: Poisson mean lam of (k - 1), g_eos


def new_state(n_units: int, w_off: np.ndarray, w_units: np.ndarray, *, pool: int, hash_size: int,
              d0: float = 0.5, theta0: float = 1.0, lam: float = 2.0, g_eos: float = 0.1) -> HPYState:
    """An empty model over ``len(w_off) - 1`` words (ids 0, 1 = BOS, EOS) and ``n_units`` units."""
    V = len(w_off) - 1
    U = n_units
    zi = lambda n: np.zeros(n, np.int64)  # noqa: E731
    em = lambda n: np.full(n, EMPTY, np.int64)  # noqa: E731
    hash_size = 1 << int(np.ceil(np.log2(max(hash_size, 16))))
    return HPYState(
        tab_size=zi(pool), tab_next=em(pool), free=np.arange(pool - 1, -1, -1, dtype=np.int64),
        n_free=np.array([pool], np.int64),
        hkeys=em(hash_size), hslot=em(hash_size), n_entries=zi(1),
        e_c=zi(hash_size // 2), e_t=zi(hash_size // 2), e_head=em(hash_size // 2), e_ctx=zi(hash_size // 2),
        ctx_c=zi(V), ctx_t=zi(V),
        w_c=zi(V), w_t=zi(V), w_head=em(V), tot1=zi(2),
        b_c=zi((U + 1) * U), b_t=zi((U + 1) * U), b_head=em((U + 1) * U), bctx_c=zi(U + 1), bctx_t=zi(U + 1),
        u_c=zi(U), u_t=zi(U), u_head=em(U), tot3=zi(2),
        w_off=np.asarray(w_off, np.int64), w_units=np.asarray(w_units, np.int64),
        d=np.full(N_LEVELS, d0), theta=np.full(N_LEVELS, theta0), length=np.array([lam, g_eos]),
    )


def n_units_of(state: HPYState) -> int:
    return len(state.u_c)


def grow(state: HPYState, w_off: np.ndarray, w_units: np.ndarray, *, min_free_tables: int,
         min_free_entries: int) -> HPYState:
    """Return a state with room for the vocabulary ``w_off`` and the given free capacity.

    Called between sweeps (never inside one): the vocabulary only grows, so old word ids and
    every count keep their meaning.  Arrays are copied only when something must grow.
    """
    s = state._asdict()
    V_old, V = len(state.w_c), len(w_off) - 1
    if V > V_old:
        for k in ("ctx_c", "ctx_t", "w_c", "w_t"):
            s[k] = np.concatenate([s[k], np.zeros(V - V_old, np.int64)])
        s["w_head"] = np.concatenate([s["w_head"], np.full(V - V_old, EMPTY, np.int64)])
    s["w_off"], s["w_units"] = np.asarray(w_off, np.int64), np.asarray(w_units, np.int64)
    if state.n_free[0] < min_free_tables:
        P_old = len(state.tab_size)
        P = max(2 * P_old, P_old + 2 * min_free_tables)
        s["tab_size"] = np.concatenate([state.tab_size, np.zeros(P - P_old, np.int64)])
        s["tab_next"] = np.concatenate([state.tab_next, np.full(P - P_old, EMPTY, np.int64)])
        nf = int(state.n_free[0])
        # the stack's top is at index n_free - 1: the new ids below, the old free ids above them
        free = np.zeros(P, np.int64)
        free[:P - P_old] = np.arange(P - 1, P_old - 1, -1)
        free[P - P_old:P - P_old + nf] = state.free[:nf]
        s["free"] = free
        s["n_free"] = np.array([nf + P - P_old], np.int64)
    n_e, H = int(state.n_entries[0]), len(state.hkeys)
    if n_e + min_free_entries > H // 2:
        H_new = H
        while n_e + min_free_entries > H_new // 2:
            H_new *= 2
        keys, slots = _rehash(state.hkeys, state.hslot, H_new)
        s["hkeys"], s["hslot"] = keys, slots
        for k in ("e_c", "e_t", "e_ctx"):
            s[k] = np.concatenate([s[k], np.zeros(H_new // 2 - len(s[k]), np.int64)])
        s["e_head"] = np.concatenate([s["e_head"], np.full(H_new // 2 - len(s["e_head"]), EMPTY, np.int64)])
    return HPYState(**s)


@njit(cache=True, inline="always")
def _hash(key, mask):
    # splitmix64-style mixing so that h << 32 | w keys spread over the table
    x = np.uint64(key)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    x = x ^ (x >> np.uint64(31))
    return np.int64(x & np.uint64(mask))


@njit(cache=True)
def _rehash(keys, slots, H_new):
    nk = np.full(H_new, EMPTY, np.int64)
    ns = np.full(H_new, EMPTY, np.int64)
    mask = H_new - 1
    for i in range(len(keys)):
        if keys[i] != EMPTY:
            j = _hash(keys[i], mask)
            while nk[j] != EMPTY:
                j = (j + 1) & mask
            nk[j] = keys[i]
            ns[j] = slots[i]
    return nk, ns


@njit(cache=True, inline="always")
def _probe(st, key):
    """The bucket of ``key``: where it is, or the empty bucket where it would go."""
    mask = len(st.hkeys) - 1
    j = _hash(key, mask)
    while st.hkeys[j] != key and st.hkeys[j] != EMPTY:
        j = (j + 1) & mask
    return j


@njit(cache=True, inline="always")
def find_entry(st, h, w):
    """Entry id of bigram (h, w), or EMPTY."""
    j = _probe(st, (h << 32) | w)
    return st.hslot[j] if st.hkeys[j] != EMPTY else EMPTY


@njit(cache=True)
def _find_or_add_entry(st, h, w):
    key = (h << 32) | w
    j = _probe(st, key)
    if st.hkeys[j] == EMPTY:
        e = st.n_entries[0]
        st.n_entries[0] = e + 1
        st.hkeys[j] = key
        st.hslot[j] = e
        st.e_ctx[e] = h
    return st.hslot[j]


# ---------------------------------------------------------------------------- tables
@njit(cache=True)
def _new_table(st, head_arr, i):
    top = st.n_free[0] - 1
    t = st.free[top]
    st.n_free[0] = top
    st.tab_size[t] = 1
    st.tab_next[t] = head_arr[i]
    head_arr[i] = t


@njit(cache=True)
def _seat(st, head_arr, i, d, new_weight):
    """Seat a customer at entry i: an existing table k w.p. prop. to (n_k - d), a new one w.p.
    prop. to ``new_weight`` = (theta + d T_ctx) p_parent.  Returns True when a table opened."""
    total = new_weight
    t = head_arr[i]
    while t != EMPTY:
        total += st.tab_size[t] - d
        t = st.tab_next[t]
    r = np.random.random() * total
    t = head_arr[i]
    while t != EMPTY:
        r -= st.tab_size[t] - d
        if r < 0.0:
            st.tab_size[t] += 1
            return False
        t = st.tab_next[t]
    _new_table(st, head_arr, i)
    return True


@njit(cache=True)
def _unseat(st, head_arr, i, n_customers):
    """Remove a customer from a table of entry i chosen prop. to its size; True if it closed."""
    r = np.random.random() * n_customers
    prev = EMPTY
    t = head_arr[i]
    while t != EMPTY:
        r -= st.tab_size[t]
        if r < 0.0 or st.tab_next[t] == EMPTY:
            break
        prev = t
        t = st.tab_next[t]
    st.tab_size[t] -= 1
    if st.tab_size[t] > 0:
        return False
    if prev == EMPTY:
        head_arr[i] = st.tab_next[t]
    else:
        st.tab_next[prev] = st.tab_next[t]
    st.tab_next[t] = EMPTY
    st.free[st.n_free[0]] = t
    st.n_free[0] += 1
    return True


# ---------------------------------------------------------------------------- predictive probabilities
@njit(cache=True, inline="always")
def _py(c, t, C, T, d, theta, base):
    """Pitman-Yor predictive: (c - d t)/(theta + C) + (theta + d T)/(theta + C) * base."""
    return (c - d * t + (theta + d * T) * base) / (theta + C)


@njit(cache=True, inline="always")
def p_unit(st, prev, u):
    """p(u | prev) of the spelling model (levels 2-3); prev = U is the word-boundary context."""
    U = len(st.u_c)
    p3 = _py(st.u_c[u], st.u_t[u], st.tot3[0], st.tot3[1], st.d[3], st.theta[3], 1.0 / U)
    i = prev * U + u
    return _py(st.b_c[i], st.b_t[i], st.bctx_c[prev], st.bctx_t[prev], st.d[2], st.theta[2], p3)


@njit(cache=True, inline="always")
def log_poisson(k, lam):
    lp = -lam + k * np.log(lam)
    for j in range(2, k + 1):
        lp -= np.log(j)
    return lp


@njit(cache=True, inline="always")
def base_word(st, w):
    """G0(w): the spelling model with its length prior (module docstring)."""
    if w == EOS:
        return st.length[1]
    U = len(st.u_c)
    a, b = st.w_off[w], st.w_off[w + 1]
    p = (1.0 - st.length[1]) * np.exp(log_poisson(b - a - 1, st.length[0]))
    prev = U
    for j in range(a, b):
        u = st.w_units[j]
        p *= p_unit(st, prev, u)
        prev = u
    return p


@njit(cache=True, inline="always")
def p_unigram(st, w, g0):
    return _py(st.w_c[w], st.w_t[w], st.tot1[0], st.tot1[1], st.d[1], st.theta[1], g0)


@njit(cache=True, inline="always")
def p_bigram(st, h, w, p1):
    """p(w | h) given p1 = p_unigram(w)."""
    e = find_entry(st, h, w)
    c = 0
    t = 0
    if e != EMPTY:
        c = st.e_c[e]
        t = st.e_t[e]
    return _py(c, t, st.ctx_c[h], st.ctx_t[h], st.d[0], st.theta[0], p1)


# ---------------------------------------------------------------------------- add / remove
@njit(cache=True)
def _add_unit(st, prev, u):
    U = len(st.u_c)
    i = prev * U + u
    p3 = _py(st.u_c[u], st.u_t[u], st.tot3[0], st.tot3[1], st.d[3], st.theta[3], 1.0 / U)
    opened = _seat(st, st.b_head, i, st.d[2], (st.theta[2] + st.d[2] * st.bctx_t[prev]) * p3)
    st.b_c[i] += 1
    st.bctx_c[prev] += 1
    if opened:
        st.b_t[i] += 1
        st.bctx_t[prev] += 1
        if _seat(st, st.u_head, u, st.d[3], (st.theta[3] + st.d[3] * st.tot3[1]) / U):
            st.u_t[u] += 1
            st.tot3[1] += 1
        st.u_c[u] += 1
        st.tot3[0] += 1


@njit(cache=True)
def _remove_unit(st, prev, u):
    U = len(st.u_c)
    i = prev * U + u
    closed = _unseat(st, st.b_head, i, st.b_c[i])
    st.b_c[i] -= 1
    st.bctx_c[prev] -= 1
    if closed:
        st.b_t[i] -= 1
        st.bctx_t[prev] -= 1
        if _unseat(st, st.u_head, u, st.u_c[u]):
            st.u_t[u] -= 1
            st.tot3[1] -= 1
        st.u_c[u] -= 1
        st.tot3[0] -= 1


@njit(cache=True)
def _add_unigram(st, w):
    g0 = base_word(st, w)
    opened = _seat(st, st.w_head, w, st.d[1], (st.theta[1] + st.d[1] * st.tot1[1]) * g0)
    st.w_c[w] += 1
    st.tot1[0] += 1
    if opened:
        st.w_t[w] += 1
        st.tot1[1] += 1
        if w != EOS:            # a new table draws the word from G0: its units join the spelling model
            prev = len(st.u_c)
            for j in range(st.w_off[w], st.w_off[w + 1]):
                _add_unit(st, prev, st.w_units[j])
                prev = st.w_units[j]


@njit(cache=True)
def _remove_unigram(st, w):
    closed = _unseat(st, st.w_head, w, st.w_c[w])
    st.w_c[w] -= 1
    st.tot1[0] -= 1
    if closed:
        st.w_t[w] -= 1
        st.tot1[1] -= 1
        if w != EOS:
            prev = len(st.u_c)
            for j in range(st.w_off[w], st.w_off[w + 1]):
                _remove_unit(st, prev, st.w_units[j])
                prev = st.w_units[j]


@njit(cache=True)
def add_bigram(st, h, w):
    """Add the token w in context h (levels 0-3, exact seating)."""
    e = _find_or_add_entry(st, h, w)
    p1 = p_unigram(st, w, base_word(st, w))
    opened = _seat(st, st.e_head, e, st.d[0], (st.theta[0] + st.d[0] * st.ctx_t[h]) * p1)
    st.e_c[e] += 1
    st.ctx_c[h] += 1
    if opened:
        st.e_t[e] += 1
        st.ctx_t[h] += 1
        _add_unigram(st, w)


@njit(cache=True)
def remove_bigram(st, h, w):
    e = find_entry(st, h, w)
    closed = _unseat(st, st.e_head, e, st.e_c[e])
    st.e_c[e] -= 1
    st.ctx_c[h] -= 1
    if closed:
        st.e_t[e] -= 1
        st.ctx_t[h] -= 1
        _remove_unigram(st, w)


# ---------------------------------------------------------------------------- hyperparameters
@njit(cache=True)
def _aux_tables(st, head_arr, i, d, acc):
    """Teh (2006) auxiliary z variables of entry i's tables: acc[1] += sum(1 - z)."""
    t = head_arr[i]
    while t != EMPTY:
        for j in range(1, st.tab_size[t]):
            if np.random.random() >= (j - 1) / (j - d):
                acc[1] += 1.0
        t = st.tab_next[t]


@njit(cache=True)
def _aux_context(C, T, d, theta, acc):
    """Auxiliary x, y of one restaurant: acc[0] += sum(1 - y), acc[2] += sum y, acc[3] += log x."""
    if C < 2:
        return
    acc[3] += np.log(max(np.random.beta(theta + 1.0, C - 1.0), 1e-300))
    for i in range(1, T):
        if np.random.random() < theta / (theta + d * i):
            acc[2] += 1.0
        else:
            acc[0] += 1.0


@njit(cache=True)
def _draw_d_theta(acc, prior):
    """d ~ Beta(a + sum(1-y), b + sum(1-z)), theta ~ Gamma(a' + sum y, 1 / (b' - sum log x))."""
    d = np.random.beta(prior[0] + acc[0], prior[1] + acc[1])
    theta = np.random.gamma(prior[2] + acc[2], 1.0 / (prior[3] - acc[3]))
    return min(max(d, 1e-6), 1.0 - 1e-6), max(theta, 1e-6)


@njit(cache=True)
def resample_hyper(st, prior, length_prior, resample_length=True):
    """Resample (d, theta) of each level by Teh's auxiliary variables, and lam by conjugacy.

    ``prior[level]`` = (a_d, b_d, a_theta, b_theta) of that level's Beta(d) and Gamma(theta),
    a float64[N_LEVELS, 4];
    ``length_prior`` = (a, b) of Gamma(lam) with lam the Poisson mean of (k - 1).
    """
    acc = np.zeros(4)
    # level 0: one restaurant per context h
    n_e = st.n_entries[0]
    # the guards skip empty restaurants before the call: passing the state costs more than the work
    for h in range(len(st.ctx_c)):
        if st.ctx_c[h] >= 2:
            _aux_context(st.ctx_c[h], st.ctx_t[h], st.d[0], st.theta[0], acc)
    for e in range(n_e):
        if st.e_head[e] != EMPTY:
            _aux_tables(st, st.e_head, e, st.d[0], acc)
    st.d[0], st.theta[0] = _draw_d_theta(acc, prior[0])
    # level 1
    acc[:] = 0.0
    _aux_context(st.tot1[0], st.tot1[1], st.d[1], st.theta[1], acc)
    for w in range(len(st.w_c)):
        if st.w_head[w] != EMPTY:
            _aux_tables(st, st.w_head, w, st.d[1], acc)
    st.d[1], st.theta[1] = _draw_d_theta(acc, prior[1])
    # level 2
    acc[:] = 0.0
    U = len(st.u_c)
    for p in range(U + 1):
        if st.bctx_c[p] >= 2:
            _aux_context(st.bctx_c[p], st.bctx_t[p], st.d[2], st.theta[2], acc)
    for i in range((U + 1) * U):
        if st.b_head[i] != EMPTY:
            _aux_tables(st, st.b_head, i, st.d[2], acc)
    st.d[2], st.theta[2] = _draw_d_theta(acc, prior[2])
    # level 3
    acc[:] = 0.0
    _aux_context(st.tot3[0], st.tot3[1], st.d[3], st.theta[3], acc)
    for u in range(U):
        if st.u_head[u] != EMPTY:
            _aux_tables(st, st.u_head, u, st.d[3], acc)
    st.d[3], st.theta[3] = _draw_d_theta(acc, prior[3])
    if not resample_length:
        return
    # Poisson length of the words drawn from G0 (one per level-1 table)
    s = 0.0
    n = 0.0
    for w in range(2, len(st.w_t)):
        if st.w_t[w] > 0:
            s += st.w_t[w] * (st.w_off[w + 1] - st.w_off[w] - 1)
            n += st.w_t[w]
    st.length[0] = max(np.random.gamma(length_prior[0] + s, 1.0 / (length_prior[1] + n)), 1e-3)


@njit(cache=True)
def seed_numba(seed):
    """Numba keeps its own RNG state; seeding it before each sweep makes runs reproducible."""
    np.random.seed(seed)
