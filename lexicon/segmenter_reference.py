"""Pure-Python reference of the lattice word segmenter (``pitman_yor.py`` + ``ffbs.py``).

The same model and the same sampler as :class:`~rescam.lexicon.segmenter.Segmenter`, written
the plain way so the compiled version can be checked against it:

* the four Pitman-Yor levels (word bigram -> word unigram -> unit bigram -> unit unigram ->
  uniform) are dicts ``key -> list of table sizes``, with ``c = sum(tables)``, ``t = len(tables)``;
  the spelling base ``G0(w) = (1 - g_eos) Poisson(k - 1; lam) prod p(u_i | u_{i-1})`` and
  ``G0(EOS) = g_eos`` exactly as :func:`~rescam.lexicon.pitman_yor.base_word`;
* the forward pass (exact log-add) and backward sampling run over the same
  :class:`~rescam.lexicon.segments.CorpusSegments` arrays, in Python loops with :mod:`math`.

It mirrors the compiled code operation for operation: the same floating-point expressions in
the same order, tables kept newest first (the compiled linked lists push new tables at the
head), and the same uniform draws, taken from ``numpy.random.RandomState(seed)``, which
produces the same stream as Numba's ``np.random`` after ``np.random.seed(seed)``.  So with one
chain and the same ``seed`` it reproduces chain 0 of ``Segmenter`` draw for draw (the tests check
this), and :func:`reference_log_z` gives the forward log Z of an utterance from the counts of a
compiled :class:`~rescam.lexicon.pitman_yor.HPYState`.

**Not implemented:** resampling of the hyperparameters (``resample_hyper``); ``d`` and
``theta`` of every level stay at their initial values (0.5, 1.0) and ``lam`` at
``settings.length_mean``.  Construct it with ``SegmenterSettings(resample_hyper=False, type_moves=0)`` and
compare with a ``Segmenter`` run with the same setting; other settings raise ``ValueError``.

It is about two orders of magnitude slower than the compiled sampler
(``benchmarks/bench_segment.py``): it is a test oracle, not a tool.
"""

from __future__ import annotations

import math

import numpy as np

from rescam.lexicon.pitman_yor import BOS, EMPTY, EOS, HPYState
from rescam.lexicon.channel import add_channel, channel_closeness, single_phoneme_units
from rescam.lexicon.segmenter import SegmenterSettings, WordLists
from rescam.lexicon.segments import CorpusSegments, Vocabulary, corpus_segments, text_lattice

__all__ = ["ReferenceHPY", "ReferenceSegmenter", "reference_forward", "reference_backward_sample",
           "reference_log_z"]


def _py(c, t, C, T, d, theta, base):
    """Pitman-Yor predictive, the same expression as ``pitman_yor._py``."""
    return (c - d * t + (theta + d * T) * base) / (theta + C)


def _log_poisson(k, lam):
    lp = -lam + k * math.log(lam)
    for j in range(2, k + 1):
        lp -= math.log(j)
    return lp


class ReferenceHPY:
    """The hierarchical Pitman-Yor counts of one chain, as Python dicts.

    ``words[w]`` is the unit-id tuple of word w (``words[0]``, ``words[1]`` = BOS, EOS).
    Level 0 keys are ``(h, w)`` in context ``h``; level 1 keys ``w``; level 2 keys ``(prev, u)``
    in context ``prev`` (``prev = U`` is the word boundary); level 3 keys ``u``.
    """

    def __init__(self, n_units: int, words, *, d=0.5, theta=1.0, lam=2.0, g_eos=0.1, rng=None):
        self.U = int(n_units)
        self.words = list(words) if words is not None else []
        self.d = [float(d)] * 4 if np.isscalar(d) else [float(x) for x in d]
        self.theta = [float(theta)] * 4 if np.isscalar(theta) else [float(x) for x in theta]
        self.lam = float(lam)
        self.g_eos = float(g_eos)
        self.tables: list[dict] = [{}, {}, {}, {}]       # per level: key -> [table sizes], newest first
        self.ctx_c: dict[int, int] = {}                  # level 0 context totals
        self.ctx_t: dict[int, int] = {}
        self.tot1 = [0, 0]
        self.bctx_c: dict[int, int] = {}                 # level 2 context totals
        self.bctx_t: dict[int, int] = {}
        self.tot3 = [0, 0]
        self.rng = rng if rng is not None else np.random.RandomState(0)

    # ------------------------------------------------------------------ conversion
    @classmethod
    def from_state(cls, st: HPYState, words) -> "ReferenceHPY":
        """The same seating as a compiled state (table order kept), hyperparameters included."""
        U = len(st.u_c)
        m = cls(U, words, d=st.d, theta=st.theta, lam=st.length[0], g_eos=st.length[1])

        def chain(head):
            out, t = [], int(head)
            while t != EMPTY:
                out.append(int(st.tab_size[t]))
                t = int(st.tab_next[t])
            return out

        for j in range(len(st.hkeys)):
            key = int(st.hkeys[j])
            if key == EMPTY:
                continue
            e = int(st.hslot[j])
            tabs = chain(st.e_head[e])
            if tabs:
                m.tables[0][(key >> 32, key & 0xFFFFFFFF)] = tabs
        for w in range(len(st.w_c)):
            tabs = chain(st.w_head[w])
            if tabs:
                m.tables[1][w] = tabs
        for i in range((U + 1) * U):
            tabs = chain(st.b_head[i])
            if tabs:
                m.tables[2][(i // U, i % U)] = tabs
        for u in range(U):
            tabs = chain(st.u_head[u])
            if tabs:
                m.tables[3][u] = tabs
        m._recount_totals()
        return m

    def _recount_totals(self) -> None:
        self.ctx_c, self.ctx_t, self.bctx_c, self.bctx_t = {}, {}, {}, {}
        for (h, _), tabs in self.tables[0].items():
            self.ctx_c[h] = self.ctx_c.get(h, 0) + sum(tabs)
            self.ctx_t[h] = self.ctx_t.get(h, 0) + len(tabs)
        self.tot1 = [sum(sum(t) for t in self.tables[1].values()), sum(len(t) for t in self.tables[1].values())]
        for (p, _), tabs in self.tables[2].items():
            self.bctx_c[p] = self.bctx_c.get(p, 0) + sum(tabs)
            self.bctx_t[p] = self.bctx_t.get(p, 0) + len(tabs)
        self.tot3 = [sum(sum(t) for t in self.tables[3].values()), sum(len(t) for t in self.tables[3].values())]

    def seating(self) -> list[dict]:
        """Per level: key -> tuple of table sizes (for comparisons)."""
        return [{k: tuple(v) for k, v in lvl.items() if v} for lvl in self.tables]

    # ------------------------------------------------------------------ predictive
    def _ct(self, level, key):
        tabs = self.tables[level].get(key)
        return (sum(tabs), len(tabs)) if tabs else (0, 0)

    def p_unit(self, prev, u):
        c3, t3 = self._ct(3, u)
        p3 = _py(c3, t3, self.tot3[0], self.tot3[1], self.d[3], self.theta[3], 1.0 / self.U)
        c2, t2 = self._ct(2, (prev, u))
        return _py(c2, t2, self.bctx_c.get(prev, 0), self.bctx_t.get(prev, 0), self.d[2], self.theta[2], p3)

    def base_word(self, w):
        if w == EOS:
            return self.g_eos
        units = self.words[w]
        p = (1.0 - self.g_eos) * math.exp(_log_poisson(len(units) - 1, self.lam))
        prev = self.U
        for u in units:
            p *= self.p_unit(prev, u)
            prev = u
        return p

    def p_unigram(self, w, g0):
        c, t = self._ct(1, w)
        return _py(c, t, self.tot1[0], self.tot1[1], self.d[1], self.theta[1], g0)

    def p_bigram(self, h, w, p1):
        c, t = self._ct(0, (h, w))
        return _py(c, t, self.ctx_c.get(h, 0), self.ctx_t.get(h, 0), self.d[0], self.theta[0], p1)

    def p_word(self, h, w):
        """p(w | h) of the full hierarchy."""
        return self.p_bigram(h, w, self.p_unigram(w, self.base_word(w)))

    # ------------------------------------------------------------------ seating
    def _seat(self, level, key, d, new_weight) -> bool:
        """Existing table k w.p. prop. to (n_k - d), a new one prop. to new_weight; True if new."""
        tabs = self.tables[level].setdefault(key, [])
        total = new_weight
        for n in tabs:
            total += n - d
        r = self.rng.random_sample() * total
        for i, n in enumerate(tabs):
            r -= n - d
            if r < 0.0:
                tabs[i] += 1
                return False
        tabs.insert(0, 1)
        return True

    def _unseat(self, level, key) -> bool:
        """Remove a customer from a table chosen prop. to its size; True if the table closed."""
        tabs = self.tables[level][key]
        r = self.rng.random_sample() * sum(tabs)
        i = 0
        while True:
            r -= tabs[i]
            if r < 0.0 or i == len(tabs) - 1:
                break
            i += 1
        tabs[i] -= 1
        if tabs[i] > 0:
            return False
        del tabs[i]
        if not tabs:
            del self.tables[level][key]
        return True

    @staticmethod
    def _inc(dct, k, by):
        dct[k] = dct.get(k, 0) + by

    def _add_unit(self, prev, u):
        c3, t3 = self._ct(3, u)
        p3 = _py(c3, t3, self.tot3[0], self.tot3[1], self.d[3], self.theta[3], 1.0 / self.U)
        opened = self._seat(2, (prev, u), self.d[2], (self.theta[2] + self.d[2] * self.bctx_t.get(prev, 0)) * p3)
        self._inc(self.bctx_c, prev, 1)
        if opened:
            self._inc(self.bctx_t, prev, 1)
            if self._seat(3, u, self.d[3], (self.theta[3] + self.d[3] * self.tot3[1]) / self.U):
                self.tot3[1] += 1
            self.tot3[0] += 1

    def _remove_unit(self, prev, u):
        closed = self._unseat(2, (prev, u))
        self._inc(self.bctx_c, prev, -1)
        if closed:
            self._inc(self.bctx_t, prev, -1)
            if self._unseat(3, u):
                self.tot3[1] -= 1
            self.tot3[0] -= 1

    def _add_unigram(self, w):
        g0 = self.base_word(w)
        opened = self._seat(1, w, self.d[1], (self.theta[1] + self.d[1] * self.tot1[1]) * g0)
        self.tot1[0] += 1
        if opened:
            self.tot1[1] += 1
            if w != EOS:
                prev = self.U
                for u in self.words[w]:
                    self._add_unit(prev, u)
                    prev = u

    def _remove_unigram(self, w):
        closed = self._unseat(1, w)
        self.tot1[0] -= 1
        if closed:
            self.tot1[1] -= 1
            if w != EOS:
                prev = self.U
                for u in self.words[w]:
                    self._remove_unit(prev, u)
                    prev = u

    def add_bigram(self, h, w):
        p1 = self.p_unigram(w, self.base_word(w))
        opened = self._seat(0, (h, w), self.d[0], (self.theta[0] + self.d[0] * self.ctx_t.get(h, 0)) * p1)
        self._inc(self.ctx_c, h, 1)
        if opened:
            self._inc(self.ctx_t, h, 1)
            self._add_unigram(w)

    def remove_bigram(self, h, w):
        closed = self._unseat(0, (h, w))
        self._inc(self.ctx_c, h, -1)
        if closed:
            self._inc(self.ctx_t, h, -1)
            self._remove_unigram(w)

    def add_path(self, words):
        h = BOS
        for w in words:
            self.add_bigram(h, w)
            h = w
        self.add_bigram(h, EOS)

    def remove_path(self, words):
        h = BOS
        for w in words:
            self.remove_bigram(h, w)
            h = w
        self.remove_bigram(h, EOS)


# ---------------------------------------------------------------------- forward / backward
def _utterance(corpus: CorpusSegments, n: int):
    s0, s1 = int(corpus.seg_off[n]), int(corpus.seg_off[n + 1])
    v0, v1 = int(corpus.node_off[n]), int(corpus.node_off[n + 1])
    return dict(n_nodes=int(corpus.n_nodes[n]), start=corpus.seg_start[s0:s1].tolist(),
                word=corpus.seg_word[s0:s1].tolist(), ac=corpus.seg_ac[s0:s1].tolist(),
                out_ptr=corpus.out_ptr[v0 + n: v1 + n + 1].tolist(),
                in_ptr=corpus.in_ptr[v0 + n: v1 + n + 1].tolist(), in_idx=corpus.in_idx[s0:s1].tolist())


def reference_forward(model: ReferenceHPY, corpus: CorpusSegments, n: int, inv_temp: float = 1.0):
    """Forward pass of utterance n: (log Z, alpha, p1), alpha and p1 per local segment.

    Segments that no path from the start node reaches get alpha = -inf.
    """
    u_ = _utterance(corpus, n)
    nn, word, ac = u_["n_nodes"], u_["word"], u_["ac"]
    out_ptr, in_ptr, in_idx = u_["out_ptr"], u_["in_ptr"], u_["in_idx"]
    alpha = [-math.inf] * len(word)
    p1 = [model.p_unigram(w, model.base_word(w)) for w in word]
    for u in range(nn - 1):
        a, b = in_ptr[u], in_ptr[u + 1]
        if u == 0:
            m = 0.0
        else:
            if a == b:
                continue                          # unreachable node: its segments keep -inf
            m = max(alpha[in_idx[k]] for k in range(a, b))
            if m == -math.inf:
                continue
        for s in range(out_ptr[u], out_ptr[u + 1]):
            w = word[s]
            acc = 0.0
            if u == 0:
                pb = model.p_bigram(BOS, w, p1[s])
                acc = pb if inv_temp == 1.0 else pb ** inv_temp
            else:
                for k in range(a, b):
                    j = in_idx[k]
                    pb = model.p_bigram(word[j], w, p1[s])
                    if inv_temp != 1.0:
                        pb = pb ** inv_temp
                    acc += math.exp(alpha[j] - m) * pb
            alpha[s] = inv_temp * ac[s] + m + math.log(acc)
    p_eos = model.p_unigram(EOS, model.base_word(EOS))
    v = nn - 1
    ins = [in_idx[k] for k in range(in_ptr[v], in_ptr[v + 1])]
    m = max(alpha[j] for j in ins)
    acc = 0.0
    for j in ins:
        acc += math.exp(alpha[j] - m + inv_temp * math.log(model.p_bigram(word[j], EOS, p_eos)))
    return m + math.log(acc), alpha, p1


def _sample_log(rng, weights):
    m = max(weights)
    tot = 0.0
    for x in weights:
        tot += math.exp(x - m)
    r = rng.random_sample() * tot
    for i, x in enumerate(weights):
        r -= math.exp(x - m)
        if r < 0.0:
            return i
    return len(weights) - 1


def reference_backward_sample(model: ReferenceHPY, corpus: CorpusSegments, n: int, alpha, p1,
                              inv_temp: float = 1.0, rng=None) -> list[int]:
    """Local segment ids of a path drawn backward from the end node, in path order."""
    rng = model.rng if rng is None else rng
    u_ = _utterance(corpus, n)
    start, word, in_ptr, in_idx = u_["start"], u_["word"], u_["in_ptr"], u_["in_idx"]
    v = u_["n_nodes"] - 1
    p_eos = model.p_unigram(EOS, model.base_word(EOS))
    ins = in_idx[in_ptr[v]: in_ptr[v + 1]]
    wts = [alpha[j] + inv_temp * math.log(model.p_bigram(word[j], EOS, p_eos)) for j in ins]
    cur = ins[_sample_log(rng, wts)]
    path = [cur]
    while start[cur] != 0:
        u = start[cur]
        ins = in_idx[in_ptr[u]: in_ptr[u + 1]]
        w = word[cur]
        wts = [alpha[j] + inv_temp * math.log(model.p_bigram(word[j], w, p1[cur])) for j in ins]
        cur = ins[_sample_log(rng, wts)]
        path.append(cur)
    return path[::-1]


def reference_log_z(state, corpus: CorpusSegments, n: int, inv_temp: float = 1.0, words=None) -> float:
    """log Z of utterance n's forward pass on the counts of ``state``.

    ``state`` is a :class:`ReferenceHPY` or a compiled ``HPYState`` (then ``words``, the
    vocabulary's unit tuples, e.g. ``Vocabulary.words``, are required); the counts are used as
    they are (nothing is removed).
    """
    if isinstance(state, HPYState):
        if words is None:
            raise ValueError("reference_log_z: pass words= (Vocabulary.words) with a compiled HPYState")
        state = ReferenceHPY.from_state(state, words)
    return reference_forward(state, corpus, n, inv_temp)[0]


# ---------------------------------------------------------------------- the segmenter
class ReferenceSegmenter:
    """One chain of the segmenter in pure Python; the surface of ``Segmenter`` with K = 1.

    With the same ``units``, ``settings`` (``resample_hyper=False``) and ``seed`` it follows
    chain 0 of ``Segmenter(..., seed=seed)`` draw for draw.
    """

    def __init__(self, units, settings: SegmenterSettings | None = None, seed: int = 0, separator: str = "",
                 unit_phonemes=None):
        self.settings = settings or SegmenterSettings(resample_hyper=False, type_moves=0)
        if self.settings.resample_hyper:
            raise ValueError("segmentation.resample_hyper: the reference segmenter does not resample "
                             "hyperparameters; use SegmenterSettings(resample_hyper=False)")
        if self.settings.type_moves:
            raise ValueError("segmentation.type_moves: the reference segmenter has no type moves; "
                             "use SegmenterSettings(type_moves=0)")
        self.vocab = Vocabulary(units, separator=separator)
        self._close = channel_closeness(self.vocab.units, unit_phonemes) if self.settings.channel.active else None
        self._single = single_phoneme_units(self.vocab.units, unit_phonemes)
        self.n_chains = 1
        # the same stream as chain 0 of Segmenter (SeedSequence(seed).spawn(K)[0] for any K)
        self.rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        self.model: ReferenceHPY | None = None
        self.corpus: CorpusSegments | None = None
        self.paths: list[list[int]] = []        # per utterance: word ids of the current path
        self.path_segs: list[list[int]] = []    # per utterance: global segment ids
        self.sweeps_done = 0
        self.log_z: list[float] = []

    def set_text(self, utterances, names=None) -> None:
        names = names or [f"utt{n:04d}" for n in range(len(utterances))]
        self.set_corpus([text_lattice(u, name) for u, name in zip(utterances, names)])

    def set_corpus(self, lattices) -> None:
        if self.corpus is not None and len(lattices) != self.corpus.n_utterances:
            raise ValueError(f"set_corpus: {len(lattices)} lattices for a sampler of "
                             f"{self.corpus.n_utterances} utterances")
        s = self.settings
        self.corpus = corpus_segments(lattices, self.vocab, max_units=s.max_units, max_paths=s.max_paths,
                                      acoustic_scale=s.acoustic_scale)
        if self._close is not None:
            self.corpus = add_channel(self.corpus, self.vocab, self._close, s.channel, self._single)
        if self.model is None:
            self.model = ReferenceHPY(len(self.vocab.units), self.vocab.words, lam=s.length_mean,
                                      g_eos=s.eos_base)
            self.paths = [[] for _ in range(self.corpus.n_utterances)]
            self.path_segs = [[] for _ in range(self.corpus.n_utterances)]
        self.model.words = self.vocab.words       # the same (growing) list object

    def _temperature(self, sweep: int) -> float:
        s = self.settings
        if sweep >= s.anneal_sweeps:
            return 1.0
        return s.anneal_start ** (1.0 - sweep / s.anneal_sweeps)

    def sweep(self) -> float:
        c, m = self.corpus, self.model
        m.rng = np.random.RandomState(int(self.rng.integers(2**31 - 1)))
        order = self.rng.permutation(c.n_utterances)
        inv_temp = 1.0 / self._temperature(self.sweeps_done)
        total = 0.0
        for n in order.tolist():
            if self.paths[n]:
                m.remove_path(self.paths[n])
            log_z, alpha, p1 = reference_forward(m, c, n, inv_temp)
            total += log_z
            segs = reference_backward_sample(m, c, n, alpha, p1, inv_temp)
            s0 = int(c.seg_off[n])
            self.paths[n] = [int(c.seg_word[s0 + s]) for s in segs]
            self.path_segs[n] = [s0 + s for s in segs]
            m.add_path(self.paths[n])
        self.sweeps_done += 1
        self.log_z.append(total)
        return total

    def run(self, sweeps: int | None = None, progress: bool = False) -> np.ndarray:
        """Run ``sweeps`` sweeps; returns their summed log Z, shape [1, sweeps]."""
        if self.corpus is None:
            raise ValueError("no corpus: call set_corpus or set_text first")
        if sweeps is None:
            sweeps = self.settings.sweeps if self.sweeps_done == 0 else self.settings.warm_sweeps
        out = np.zeros((1, sweeps))
        for i in range(sweeps):
            out[0, i] = self.sweep()
            if progress:
                print(f"reference sweep {i + 1}/{sweeps}", flush=True)
        return out

    def lists(self) -> WordLists:
        words = [[[self.vocab.spell(w) for w in p] for p in self.paths]]
        return WordLists(words=words, names=self.corpus.names)
