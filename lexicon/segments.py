"""Candidate words of unit lattices, as flat arrays for the compiled sampler.

A *segment* is a (start node, end node, unit string) triple of one lattice: a candidate word.
For every start node the lattice is expanded unit by unit up to ``max_units`` units; partial
paths that reach the same node with the same units are merged by log-adding their scores
(exact), and at each depth at most ``max_paths`` partial paths survive (a beam, best acoustic
score first).  With ``max_paths`` at least the number of distinct unit strings of every
depth the segment set is the lattice's exact word expansion; the sampler is exact on the
segment set.  On 1-best text (a linear lattice) the beam never binds.

Units are the lattice's labels (phonemes or syllables), interned through :class:`Vocabulary`,
which also interns words (unit-id tuples) with ids 0 = BOS and 1 = EOS reserved.
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import itemgetter

import numpy as np

from rescam.lexicon.lattice import Lattice, LatticeError, logaddexp


class Vocabulary:
    """Units (a fixed inventory) and words (grows as lattices are added); ids are stable."""

    def __init__(self, units, separator: str = ""):
        units = tuple(units)
        if not units:
            raise ValueError("unit inventory is empty")
        if len(set(units)) != len(units):
            raise ValueError("unit inventory has duplicates")
        self.units = units
        self.unit_id = {u: i for i, u in enumerate(units)}
        self.separator = separator
        self.words: list[tuple[int, ...]] = [(), ()]   # BOS, EOS
        self.word_id: dict[tuple[int, ...], int] = {}
        self._off = [0, 0, 0]
        self._units: list[int] = []

    def __len__(self) -> int:
        return len(self.words)

    def intern(self, unit_ids: tuple[int, ...]) -> int:
        w = self.word_id.get(unit_ids)
        if w is None:
            w = len(self.words)
            self.words.append(unit_ids)
            self.word_id[unit_ids] = w
            self._units.extend(unit_ids)
            self._off.append(len(self._units))
            self._arrays = None
        return w

    def spell(self, w: int) -> str:
        if w < 2:
            return ("<s>", "</s>")[w]
        return self.separator.join(self.units[u] for u in self.words[w])

    def lookup(self, word_units) -> int | None:
        """Word id of a unit-label sequence, or None if the word never occurred."""
        try:
            key = tuple(self.unit_id[u] for u in word_units)
        except KeyError:
            return None
        return self.word_id.get(key)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(w_off, w_units): word w spells ``w_units[w_off[w]:w_off[w+1]]``."""
        if getattr(self, "_arrays", None) is None:
            self._arrays = (np.asarray(self._off, np.int64), np.asarray(self._units, np.int64))
        return self._arrays


@dataclass
class CorpusSegments:
    """Flat segment arrays of N lattices (see ``ffbs.sweep`` for the layout)."""

    n_nodes: np.ndarray      # int64[N]
    node_off: np.ndarray     # int64[N + 1]
    seg_off: np.ndarray      # int64[N + 1]
    seg_start: np.ndarray    # int64[S], local node ids, sorted by start within an utterance
    seg_end: np.ndarray
    seg_word: np.ndarray
    seg_ac: np.ndarray       # float64[S]
    out_ptr: np.ndarray      # int64[sum(n_nodes) + N]
    in_ptr: np.ndarray
    in_idx: np.ndarray       # int64[S], local segment ids by end node
    longest: np.ndarray      # int64[N]: most units on a path (bounds the words of a path)
    names: tuple[str, ...]

    @property
    def n_utterances(self) -> int:
        return len(self.n_nodes)

    def max_segments(self) -> int:
        return int(np.max(np.diff(self.seg_off)))

    def max_in_degree(self) -> int:
        return int(max(np.max(np.diff(self.in_ptr[self.node_off[n] + n: self.node_off[n + 1] + n + 1]))
                       for n in range(self.n_utterances)))


def _topological_renumbering(lat: Lattice) -> np.ndarray:
    """new id of each node: start -> 0, end -> n - 1, arcs go from lower to higher ids."""
    order = list(lat.topological_order)
    order.remove(lat.start)
    order.remove(lat.end)
    order = [lat.start] + order + [lat.end]
    new = np.empty(lat.n_nodes, np.int64)
    new[np.asarray(order)] = np.arange(lat.n_nodes)
    return new


def lattice_segments(lat: Lattice, vocab: Vocabulary, *, max_units: int, max_paths: int,
                     acoustic_scale: float = 1.0, lm_scale: float = 0.0):
    """Segments of one lattice: arrays (start, end, word, ac) sorted by start, and n_nodes."""
    lat = lat.remove_epsilons()
    for a, lab in enumerate(lat.labels):
        if lab not in vocab.unit_id:
            raise LatticeError(f"{lat.name}: arc {a} has label {lab!r}, which is not a unit of the "
                               f"inventory ({len(vocab.units)} units)")
    renum = _topological_renumbering(lat)
    src, dst = renum[lat.src], renum[lat.dst]
    lab_id = np.array([vocab.unit_id[lab] for lab in lat.labels], np.int64)
    # By default only acoustic scores count: the segmenter's word model takes the place of the
    # recognition LM whose scores the lattice may carry in ``lm`` (lm_scale > 0 keeps them).
    score = acoustic_scale * lat.ac + lm_scale * lat.lm
    # each arc as Python (end node, unit, score): the walk below adds the same doubles NumPy would
    arc_of = list(zip(dst.tolist(), lab_id.tolist(), score.tolist()))
    out: list[list[tuple[int, int, float]]] = [[] for _ in range(lat.n_nodes)]
    for a, s in enumerate(src.tolist()):
        out[s].append(arc_of[a])
    starts, ends, words, acs = [], [], [], []
    word_id = vocab.word_id
    for u in range(lat.n_nodes - 1):
        frontier: dict[tuple[int, tuple[int, ...]], float] = {(u, ()): 0.0}
        for _ in range(max_units):
            nxt: dict[tuple[int, tuple[int, ...]], float] = {}
            for (v, units), sc in frontier.items():
                for w, lab, arc_score in out[v]:
                    key = (w, units + (lab,))
                    val = sc + arc_score
                    old = nxt.get(key)
                    nxt[key] = val if old is None else logaddexp(old, val)
            if not nxt:
                break
            if len(nxt) > max_paths:
                # best first, ties in insertion order (a stable sort, reversed, keeps it)
                keep = sorted(nxt.items(), key=itemgetter(1), reverse=True)[:max_paths]
                nxt = dict(keep)
            for (v, units), sc in nxt.items():
                w = word_id.get(units)          # intern's lookup, without a call for known words
                starts.append(u); ends.append(v); words.append(vocab.intern(units) if w is None else w)
                acs.append(sc)
            frontier = nxt
    longest = _longest_path(lat.n_nodes, src, dst)
    return (np.asarray(starts, np.int64), np.asarray(ends, np.int64), np.asarray(words, np.int64),
            np.asarray(acs, np.float64), lat.n_nodes, longest)


def _longest_path(n: int, src: np.ndarray, dst: np.ndarray) -> int:
    best = [0] * n
    sl, dl = src.tolist(), dst.tolist()
    for a in np.argsort(src, kind="stable").tolist():
        best[dl[a]] = max(best[dl[a]], best[sl[a]] + 1)
    return best[n - 1]


def corpus_segments(lattices, vocab: Vocabulary, *, max_units: int = 8, max_paths: int = 24,
                    acoustic_scale: float = 1.0, lm_scale: float = 0.0) -> CorpusSegments:
    """Segment arrays of every lattice (interning new words into ``vocab``)."""
    if max_units < 1:
        raise ValueError(f"max_units must be >= 1, got {max_units}")
    if max_paths < 1:
        raise ValueError(f"max_paths must be >= 1, got {max_paths}")
    parts = [lattice_segments(lat, vocab, max_units=max_units, max_paths=max_paths,
                              acoustic_scale=acoustic_scale, lm_scale=lm_scale) for lat in lattices]
    if not parts:
        raise ValueError("no utterances to segment")
    n_nodes = np.array([p[4] for p in parts], np.int64)
    return assemble(n_nodes, np.array([p[5] for p in parts], np.int64), tuple(lat.name for lat in lattices),
                    np.array([len(p[0]) for p in parts], np.int64), *(np.concatenate([p[i] for p in parts])
                                                                      for i in range(4)))


def assemble(n_nodes, longest, names, seg_counts, seg_start, seg_end, seg_word, seg_ac) -> CorpusSegments:
    """A :class:`CorpusSegments` from the segments of every utterance, concatenated in utterance
    order and sorted by start node within each (``seg_counts[n]`` of them in utterance n)."""
    seg_off = np.concatenate([[0], np.cumsum(seg_counts)]).astype(np.int64)
    out_ptr, in_ptr, in_idx = [], [], []
    for n, nn in enumerate(n_nodes):
        st, en = seg_start[seg_off[n]:seg_off[n + 1]], seg_end[seg_off[n]:seg_off[n + 1]]
        out_ptr.append(np.concatenate([[0], np.cumsum(np.bincount(st, minlength=nn))]))
        in_ptr.append(np.concatenate([[0], np.cumsum(np.bincount(en, minlength=nn))]))
        in_idx.append(np.argsort(en, kind="stable"))
    return CorpusSegments(
        n_nodes=np.asarray(n_nodes, np.int64), node_off=np.concatenate([[0], np.cumsum(n_nodes)]).astype(np.int64),
        seg_off=seg_off, seg_start=np.asarray(seg_start, np.int64), seg_end=np.asarray(seg_end, np.int64),
        seg_word=np.asarray(seg_word, np.int64), seg_ac=np.asarray(seg_ac, np.float64),
        out_ptr=np.concatenate(out_ptr).astype(np.int64), in_ptr=np.concatenate(in_ptr).astype(np.int64),
        in_idx=np.concatenate(in_idx).astype(np.int64), longest=np.asarray(longest, np.int64), names=tuple(names))


def text_lattice(units, name: str) -> Lattice:
    """1-best text input: the linear lattice of a unit sequence (no acoustic scores)."""
    units = tuple(units)
    if not units:
        raise LatticeError(f"{name}: empty utterance; it needs at least one unit")
    return Lattice.linear(units, name=name)


__all__ = ["Vocabulary", "CorpusSegments", "assemble", "corpus_segments", "lattice_segments", "text_lattice"]
