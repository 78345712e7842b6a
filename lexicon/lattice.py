"""Weighted lattices: a DAG whose arcs carry a label, an acoustic log score and an LM log score.

One type serves every lattice of the pipeline (paper Sec. 3.3.1): phoneme lattices from the
(simulated or real) recognizer, word lattices from recognition with a language model, and the
syllable lattices that feed unsupervised word segmentation.  Scores are natural-log
probabilities (HTK SLF stores them that way too); an arc's total score is
``acoustic_scale * ac + lm_scale * lm``.  Epsilon arcs (label :data:`EPS`) emit nothing.

All algorithms run over a topological order, so a cycle, a NaN score or a lattice with no
path from ``start`` to ``end`` is rejected when the lattice is built, with a message that
names the lattice and the field.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

#: Label of an arc that emits nothing.  Readers map their own null labels (SLF ``!NULL``,
#: OpenFst ``<eps>`` / ``0``) to this.
EPS = "<eps>"


class LatticeError(ValueError):
    """A malformed lattice; the message names the lattice (file / utterance) and the field."""


_LOG2 = math.log(2.0)


def logaddexp(x: float, y: float) -> float:
    """``log(exp(x) + exp(y))`` of two Python floats: NumPy's ``npy_logaddexp`` step for step (the
    same libm ``exp`` and ``log1p``), so the same double as ``float(np.logaddexp(x, y))``
    (``tests/test_lattice.py``), without a NumPy scalar call per log-add in the lattice loops."""
    if x == y:          # also -inf, -inf
        return x + _LOG2
    d = x - y
    if d > 0:
        return x + math.log1p(math.exp(-d))
    if d <= 0:
        return y + math.log1p(math.exp(d))
    return d            # NaN


def _logsumexp(values: np.ndarray) -> float:
    if values.size == 0:
        return -np.inf
    m = float(np.max(values))
    if m == -np.inf:
        return -np.inf
    return m + float(np.log(np.sum(np.exp(values - m))))


@dataclass(frozen=True, eq=False)
class Lattice:
    """A weighted DAG with ``n_nodes`` nodes, arcs ``src[a] -> dst[a]`` labelled ``labels[a]``.

    ``ac`` and ``lm`` are natural-log scores per arc (``lm`` defaults to zeros); ``times`` are
    optional node times in seconds.  Build with keyword arguments; the constructor validates.
    """

    n_nodes: int
    src: np.ndarray
    dst: np.ndarray
    labels: tuple[str, ...]
    ac: np.ndarray
    lm: np.ndarray | None = None
    start: int = 0
    end: int | None = None
    name: str = "lattice"
    times: np.ndarray | None = None
    _topo: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        n_arcs = len(self.labels)
        set_(self, "labels", tuple(str(lab) for lab in self.labels))
        set_(self, "src", np.asarray(self.src, dtype=np.int64).reshape(-1))
        set_(self, "dst", np.asarray(self.dst, dtype=np.int64).reshape(-1))
        set_(self, "ac", np.asarray(self.ac, dtype=np.float64).reshape(-1))
        lm = np.zeros(n_arcs) if self.lm is None else np.asarray(self.lm, dtype=np.float64).reshape(-1)
        set_(self, "lm", lm)
        if self.end is None:
            set_(self, "end", int(self.n_nodes) - 1)
        if self.times is not None:
            set_(self, "times", np.asarray(self.times, dtype=np.float64).reshape(-1))
        self._validate(n_arcs)
        out = self.out_arcs()
        set_(self, "_topo", self._topological_order(out))
        # every score is finite (checked above), so a path has a finite score iff it exists: a
        # reachability pass says what forward()[end] > -inf would, without the log-adds
        if not self._reaches_end(out):
            raise LatticeError(f"{self.name}: no path from start node {self.start} to end node {self.end}")

    # ------------------------------------------------------------------ validation
    def _validate(self, n_arcs: int) -> None:
        name = self.name
        if int(self.n_nodes) < 1:
            raise LatticeError(f"{name}: n_nodes must be >= 1, got {self.n_nodes}")
        for fld in ("src", "dst", "ac", "lm"):
            if getattr(self, fld).shape != (n_arcs,):
                raise LatticeError(f"{name}: field '{fld}' has {getattr(self, fld).shape[0]} entries, "
                                   f"expected one per arc ({n_arcs})")
        for fld in ("src", "dst"):
            bad = np.flatnonzero((getattr(self, fld) < 0) | (getattr(self, fld) >= self.n_nodes))
            if bad.size:
                raise LatticeError(f"{name}: arc {bad[0]} field '{fld}' = {getattr(self, fld)[bad[0]]} "
                                   f"is not a node id in [0, {self.n_nodes})")
        for fld in ("ac", "lm"):
            bad = np.flatnonzero(~np.isfinite(getattr(self, fld)))
            if bad.size:
                raise LatticeError(f"{name}: arc {bad[0]} field '{fld}' is {getattr(self, fld)[bad[0]]}; "
                                   "scores must be finite log probabilities")
        for fld in ("start", "end"):
            v = getattr(self, fld)
            if not 0 <= int(v) < self.n_nodes:
                raise LatticeError(f"{name}: field '{fld}' = {v} is not a node id in [0, {self.n_nodes})")
        if self.times is not None and self.times.shape != (self.n_nodes,):
            raise LatticeError(f"{name}: field 'times' needs one entry per node ({self.n_nodes})")

    def _reaches_end(self, out: list[list[int]]) -> bool:
        reach = [False] * self.n_nodes
        reach[self.start] = True
        dst = self.dst.tolist()
        for v in self._topo.tolist():
            if reach[v]:
                for a in out[v]:
                    reach[dst[a]] = True
        return reach[self.end]

    def _topological_order(self, out: list[list[int]] | None = None) -> np.ndarray:
        indeg = np.bincount(self.dst, minlength=self.n_nodes).tolist()
        out = self.out_arcs() if out is None else out
        dst = self.dst.tolist()
        order, stack = [], [v for v in range(self.n_nodes) if indeg[v] == 0]
        while stack:
            v = stack.pop()
            order.append(v)
            for a in out[v]:
                w = dst[a]
                indeg[w] -= 1
                if indeg[w] == 0:
                    stack.append(w)
        if len(order) < self.n_nodes:
            cyc = next(v for v in range(self.n_nodes) if indeg[v] > 0)
            raise LatticeError(f"{self.name}: arcs form a cycle (through node {cyc}); a lattice must be a DAG")
        return np.asarray(order, dtype=np.int64)

    # ------------------------------------------------------------------ structure
    @property
    def n_arcs(self) -> int:
        return len(self.labels)

    @property
    def topological_order(self) -> np.ndarray:
        return self._topo

    def out_arcs(self) -> list[list[int]]:
        out: list[list[int]] = [[] for _ in range(self.n_nodes)]
        for a, s in enumerate(self.src.tolist()):
            out[s].append(a)
        return out

    def in_arcs(self) -> list[list[int]]:
        inc: list[list[int]] = [[] for _ in range(self.n_nodes)]
        for a, d in enumerate(self.dst.tolist()):
            inc[d].append(a)
        return inc

    def scores(self, acoustic_scale: float = 1.0, lm_scale: float = 1.0) -> np.ndarray:
        """Total log score per arc: ``acoustic_scale * ac + lm_scale * lm``."""
        return acoustic_scale * self.ac + lm_scale * self.lm

    @classmethod
    def linear(cls, tokens, *, ac=None, name: str = "lattice") -> "Lattice":
        """The one-path lattice of a token sequence (1-best text input)."""
        tokens = tuple(tokens)
        if not tokens:
            raise LatticeError(f"{name}: empty token sequence; an utterance needs at least one token")
        n = len(tokens)
        return cls(n_nodes=n + 1, src=np.arange(n), dst=np.arange(1, n + 1), labels=tokens,
                   ac=np.zeros(n) if ac is None else ac, name=name)

    # ------------------------------------------------------------------ log-semiring sums
    def forward(self, acoustic_scale: float = 1.0, lm_scale: float = 1.0) -> np.ndarray:
        """alpha[v] = log sum over paths start -> v of the path score (exact log-add)."""
        w = self.scores(acoustic_scale, lm_scale)
        alpha = np.full(self.n_nodes, -np.inf)
        alpha[self.start] = 0.0
        inc = self.in_arcs()
        for v in self._topo:
            if inc[v] and v != self.start:
                arcs = np.asarray(inc[v])
                alpha[v] = _logsumexp(alpha[self.src[arcs]] + w[arcs])
        return alpha

    def backward(self, acoustic_scale: float = 1.0, lm_scale: float = 1.0) -> np.ndarray:
        """beta[v] = log sum over paths v -> end of the path score."""
        w = self.scores(acoustic_scale, lm_scale)
        beta = np.full(self.n_nodes, -np.inf)
        beta[self.end] = 0.0
        out = self.out_arcs()
        for v in self._topo[::-1]:
            if out[v] and v != self.end:
                arcs = np.asarray(out[v])
                beta[v] = _logsumexp(beta[self.dst[arcs]] + w[arcs])
        return beta

    def log_total(self, acoustic_scale: float = 1.0, lm_scale: float = 1.0) -> float:
        return float(self.forward(acoustic_scale, lm_scale)[self.end])

    def arc_posteriors(self, acoustic_scale: float = 1.0, lm_scale: float = 1.0) -> np.ndarray:
        """p(arc on the path | lattice), by forward-backward in the log semiring."""
        alpha = self.forward(acoustic_scale, lm_scale)
        beta = self.backward(acoustic_scale, lm_scale)
        logp = alpha[self.src] + self.scores(acoustic_scale, lm_scale) + beta[self.dst] - alpha[self.end]
        return np.exp(logp)

    # ------------------------------------------------------------------ N-best, pruning
    def nbest(self, n: int = 10, *, acoustic_scale: float = 1.0, lm_scale: float = 1.0,
              unique: bool = True, keep_eps: bool = False) -> list[tuple[tuple[str, ...], float]]:
        """The ``n`` best paths as (labels, log score), best first.

        Exact k-best on the DAG: each node keeps its ``k`` best suffixes (reverse topological
        order).  With ``unique`` paths that read the same labels (epsilons dropped) count once,
        scored by their best path.
        """
        if n < 1:
            raise ValueError(f"nbest: n must be >= 1, got {n}")
        w = self.scores(acoustic_scale, lm_scale)
        k = n
        while True:
            paths = self._kbest_paths(k, w)
            result, seen = [], set()
            for score, arcs in paths:
                labels = tuple(self.labels[a] for a in arcs if keep_eps or self.labels[a] != EPS)
                if unique and labels in seen:
                    continue
                seen.add(labels)
                result.append((labels, score))
                if len(result) == n:
                    return result
            if len(paths) < k:           # the lattice has no more paths
                return result
            k *= 2

    def _kbest_paths(self, k: int, w: np.ndarray) -> list[tuple[float, list[int]]]:
        out = self.out_arcs()
        dst, wl = self.dst.tolist(), w.tolist()     # Python floats: the same double sums as NumPy's
        # best[v]: list of (score, arc, rank in best[dst]) sorted best first
        best: list[list[tuple[float, int, int]]] = [[] for _ in range(self.n_nodes)]
        best[self.end] = [(0.0, -1, -1)]
        for v in reversed(self._topo.tolist()):
            if v == self.end:
                continue
            cands = [(wl[a] + sfx[0], a, r) for a in out[v] for r, sfx in enumerate(best[dst[a]])]
            best[v] = heapq.nlargest(k, cands, key=lambda c: c[0])
        paths = []
        for score, a, r in best[self.start]:
            arcs = []
            while a >= 0:
                arcs.append(a)
                a, r = best[dst[a]][r][1], best[dst[a]][r][2]
            paths.append((float(score), arcs))
        return paths

    def prune(self, *, min_posterior: float = 0.0, beam: float | None = None,
              acoustic_scale: float = 1.0, lm_scale: float = 1.0) -> "Lattice":
        """Drop arcs whose posterior is below ``min_posterior`` or whose best path through them
        scores more than ``beam`` (log units) below the best path; unreachable nodes go too."""
        w = self.scores(acoustic_scale, lm_scale)
        keep = np.ones(self.n_arcs, bool)
        if min_posterior > 0:       # every posterior is >= 0: no forward-backward needed
            alpha = self.forward(acoustic_scale, lm_scale)
            beta = self.backward(acoustic_scale, lm_scale)
            keep = np.exp(alpha[self.src] + w + beta[self.dst] - alpha[self.end]) >= min_posterior
        if beam is not None:
            va, vb = self._viterbi_both(w)
            through = va[self.src] + w + vb[self.dst]
            # tolerance: sums in another order round differently, and the best path must stay
            keep &= through >= va[self.end] - beam - 1e-9 * max(1.0, abs(va[self.end]))
        return self.subset(np.flatnonzero(keep))

    def _viterbi_both(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Python floats: the same IEEE double sums and maxima as NumPy's, without an array per node
        va = [-math.inf] * self.n_nodes; va[self.start] = 0.0
        vb = [-math.inf] * self.n_nodes; vb[self.end] = 0.0
        inc, out = self.in_arcs(), self.out_arcs()
        src, dst, wl, topo = self.src.tolist(), self.dst.tolist(), w.tolist(), self._topo.tolist()
        for v in topo:
            if inc[v] and v != self.start:
                va[v] = max(va[src[a]] + wl[a] for a in inc[v])
        for v in reversed(topo):
            if out[v] and v != self.end:
                vb[v] = max(vb[dst[a]] + wl[a] for a in out[v])
        return np.asarray(va), np.asarray(vb)

    def subset(self, arcs) -> "Lattice":
        """The lattice of the given arcs, trimmed to nodes on a start -> end path, renumbered."""
        arcs = np.asarray(arcs, dtype=np.int64)
        src, dst = self.src[arcs], self.dst[arcs]
        # keep arcs on some start->end path within the subset
        fwd = [False] * self.n_nodes; fwd[self.start] = True
        bwd = [False] * self.n_nodes; bwd[self.end] = True
        rank = np.empty(self.n_nodes, np.int64); rank[self._topo] = np.arange(self.n_nodes)
        order = np.argsort(rank[src], kind="stable").tolist()
        sl, dl = src.tolist(), dst.tolist()
        for i in order:
            if fwd[sl[i]]:
                fwd[dl[i]] = True
        for i in reversed(order):
            if bwd[dl[i]]:
                bwd[sl[i]] = True
        ok = np.asarray(fwd, bool)[src] & np.asarray(bwd, bool)[dst]
        arcs = arcs[ok]
        nodes = np.unique(np.concatenate([[self.start, self.end], self.src[arcs], self.dst[arcs]]))
        remap = -np.ones(self.n_nodes, np.int64); remap[nodes] = np.arange(nodes.size)
        return Lattice(n_nodes=int(nodes.size), src=remap[self.src[arcs]], dst=remap[self.dst[arcs]],
                       labels=tuple(self.labels[a] for a in arcs), ac=self.ac[arcs], lm=self.lm[arcs],
                       start=int(remap[self.start]), end=int(remap[self.end]), name=self.name,
                       times=None if self.times is None else self.times[nodes])

    def remove_epsilons(self) -> "Lattice":
        """An equivalent lattice without epsilon arcs (exact in the log semiring).

        Each epsilon-free arc ``u -a-> v`` is replaced by arcs ``u' -a-> v`` from every node
        ``u'`` whose epsilon closure reaches ``u``; the closure's log-summed epsilon score is
        folded into ``ac``.  The end node stays the end through a closure of its own.
        Exact for the total score at ``acoustic_scale = lm_scale = 1`` (where epsilon paths
        merge, their summed score cannot be split between ``ac`` and ``lm`` for every scale).
        Paths that read nothing at all (start to end through epsilons only) cannot be kept;
        a lattice with nothing else raises ``LatticeError``.
        """
        is_eps = np.array([lab == EPS for lab in self.labels], bool)
        if not is_eps.any():
            return self
        n, out = self.n_nodes, self.out_arcs()
        is_eps = is_eps.tolist()
        dst_l, ac_l, lm_l = self.dst.tolist(), self.ac.tolist(), self.lm.tolist()   # the same doubles
        # closure[u] = {v: log sum of eps-path scores u -> v}, by reverse topological order
        closure: list[dict[int, tuple[float, float]]] = [dict() for _ in range(n)]
        for u in reversed(self._topo.tolist()):
            cl = {u: (0.0, 0.0)}
            for a in out[u]:
                if not is_eps[a]:
                    continue
                for v, (sa, sl) in closure[dst_l[a]].items():
                    ta, tl = ac_l[a] + sa, lm_l[a] + sl
                    if v in cl:
                        # Merge the *totals* (log-adding ac and lm separately overcounts); the
                        # lm of the better path is kept and the rest of the sum goes into ac.
                        total = logaddexp(cl[v][0] + cl[v][1], ta + tl)
                        tl = cl[v][1] if cl[v][0] + cl[v][1] >= ta + tl else tl
                        ta = total - tl
                    cl[v] = (float(ta), float(tl))
            closure[u] = cl
        src, dst, labels, ac, lm = [], [], [], [], []
        for u in range(n):
            for v, (sa, sl) in closure[u].items():
                for a in out[v]:
                    if is_eps[a]:
                        continue
                    src.append(u); dst.append(dst_l[a]); labels.append(self.labels[a])
                    ac.append(sa + ac_l[a]); lm.append(sl + lm_l[a])
        if not src:
            raise LatticeError(f"{self.name}: every path reads the empty sequence; "
                               "nothing is left once epsilons are removed")
        # paths that end in epsilons: route them to the end through a final closure
        end = self.end
        finals = [u for u in range(n) if end in closure[u] and u != end]
        if finals:
            new_end = n
            src_f, dst_f = [], []
            final_set = set(finals)
            for i in range(len(src)):
                if dst[i] in final_set:
                    sa, sl = closure[dst[i]][end]
                    src_f.append(src[i]); dst_f.append(new_end)
                    labels.append(labels[i]); ac.append(ac[i] + sa); lm.append(lm[i] + sl)
            src += src_f; dst += dst_f
            for i in range(len(src)):
                if dst[i] == end:
                    dst[i] = new_end
            lat = Lattice(n_nodes=n + 1, src=src, dst=dst, labels=labels, ac=ac, lm=lm,
                          start=self.start, end=new_end, name=self.name)
        else:
            lat = Lattice(n_nodes=n, src=src, dst=dst, labels=labels, ac=ac, lm=lm,
                          start=self.start, end=end, name=self.name)
        return lat.subset(np.arange(lat.n_arcs))
