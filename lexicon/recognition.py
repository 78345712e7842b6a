"""Recognition of phoneme lattices with a lexicon and an n-gram LM (paper Sec. 3.3.1).

``recognize`` turns a phoneme lattice into a word lattice and its N-best word sequences:

(a) **Lexicon matching.**  A trie of the lexicon (the words learned so far plus every syllable)
    is walked along the epsilon-free phoneme lattice from every node; every lattice path
    ``u -> v`` that spells word ``w`` contributes to one word arc ``u -w-> v`` whose ``ac`` is the
    log-sum of those paths' acoustic scores (forward score, not Viterbi).
(b) **LM composition.**  Nodes are expanded into (phoneme-lattice node, LM state) pairs, the LM
    state standing for the last ``order - 1`` words (histories the LM cannot distinguish share a
    state), so every word arc carries its exact LM log probability in ``lm``; a final ``</s>``
    arc into a new end node carries log p(</s> | history).  The word insertion penalty is added
    to the *acoustic* field as ``penalty / acoustic_scale`` of every word arc, so that
    ``acoustic_scale * ac + lm_scale * lm`` (the lattice's ordinary total score, what
    :meth:`Lattice.nbest` ranks by) equals ``acoustic_scale * acoustic + lm_scale * lm +
    penalty`` per word, while ``lm`` stays the exact LM log probability.
(c) **N-best** word sequences of the composed lattice (exact k-best, ``Lattice.nbest``);
    ``n_best=0`` skips them, for callers that read only the word lattice (Algorithm 1's
    iterations before the last: the lattice goes on to segmentation, the N-best nowhere).

``word_to_syllable_lattice`` then divides each word arc's score equally over the word's syllables
(Sec. 3.3.1: the word lattices are converted to syllable lattices for unsupervised word
segmentation), and ``syllable_lattice_to_phoneme_lattice`` splits syllables into phonemes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .lattice import EPS, Lattice, logaddexp
from .ngram import EOS, LanguageModel
from .phonemes import JULIUS_PHONEMES, JULIUS_SPECIAL_MORAE, JULIUS_VOWELS, romaji_to_phonemes, \
    syllabify, syllable_inventory

__all__ = ["Recognition", "recognize", "recognize_corpus", "Lexicon", "syllable_lexicon", "build_lexicon",
           "word_to_syllable_lattice", "syllable_lattice_to_phoneme_lattice", "syllable_label",
           "recognition_kwargs"]

_PHONEMES = frozenset(JULIUS_PHONEMES)


def syllable_label(syllable: tuple[str, ...]) -> str:
    """A syllable's romaji label: its phonemes joined (``("ky", "o") -> "kyo"``)."""
    return "".join(syllable)


def syllable_lexicon() -> dict[str, tuple[str, ...]]:
    """Every syllable of the initial LM (Sec. 3.3.1) plus each consonant alone.

    :func:`~rescam.lexicon.phonemes.syllabify` makes a consonant without a following vowel (a
    recognition error) a unit of its own, so the lone consonants keep every phoneme lattice
    spellable by the lexicon.
    """
    sylls = list(syllable_inventory())
    sylls += [(p,) for p in JULIUS_PHONEMES if p not in JULIUS_VOWELS and p not in JULIUS_SPECIAL_MORAE]
    return {syllable_label(s): tuple(s) for s in sylls}


def build_lexicon(words=()) -> dict[str, tuple[str, ...]]:
    """``syllable_lexicon()`` plus the given romaji ``words``."""
    lex = syllable_lexicon()
    lex.update({w: romaji_to_phonemes(w) for w in words})
    return lex


class Lexicon:
    """A validated lexicon (word -> phonemes) as a trie; build once, recognise many lattices.

    ``variants`` (word -> phoneme strings) gives words extra pronunciations, each read at log
    weight ``variant_score`` on top of the lattice's acoustic score (the channel of
    ``rescam.lexicon.channel.pronunciation_variants``); ``words`` keeps the canonical ones."""

    def __init__(self, lexicon: Mapping[str, tuple[str, ...] | str], variants: Mapping | None = None,
                 variant_score: float = 0.0):
        if not lexicon:
            raise ValueError("lexicon is empty; recognition needs at least one word")
        if not math.isfinite(variant_score):
            raise ValueError(f"variant_score: must be finite, got {variant_score!r}")
        self.words: dict[str, tuple[str, ...]] = {}
        self.children: list[dict[str, int]] = [{}]
        self.ends: list[list[tuple[str, float]]] = [[]]
        for w, phones in lexicon.items():
            self.words[w] = self._checked(w, phones)
            self._insert(w, self.words[w], 0.0)
        for w, spellings in (variants or {}).items():
            if w not in self.words:
                raise ValueError(f"variants[{w!r}]: not a word of the lexicon")
            for phones in spellings:
                self._insert(w, self._checked(w, phones), float(variant_score))

    @staticmethod
    def _checked(w: str, phones) -> tuple[str, ...]:
        phones = romaji_to_phonemes(phones) if isinstance(phones, str) else tuple(phones)
        if not phones:
            raise ValueError(f"lexicon[{w!r}]: a word needs at least one phoneme")
        bad = [p for p in phones if p not in _PHONEMES]
        if bad:
            raise ValueError(f"lexicon[{w!r}]: unknown phoneme {bad[0]!r}")
        if w in (EOS, EPS):
            raise ValueError(f"lexicon: {w!r} is reserved")
        return phones

    def _insert(self, word: str, phones: tuple[str, ...], score: float) -> None:
        t = 0
        for p in phones:
            nxt = self.children[t].get(p)
            if nxt is None:
                nxt = len(self.children)
                self.children[t][p] = nxt
                self.children.append({}); self.ends.append([])
            t = nxt
        self.ends[t].append((word, score))

    def match(self, lat: Lattice) -> list[list[tuple[int, str, float]]]:
        """Word arcs by source node: ``by_src[u] = [(v, word, log-sum acoustic), ...]``.

        ``lat`` must be epsilon-free.  Paths reaching the same (node, trie node) merge by
        log-add, so the walk is linear in the number of such pairs, not in the number of paths;
        a word that reaches the same node by several pronunciations gets one arc, their log-sum.
        """
        out = [[] for _ in range(lat.n_nodes)]
        for a in range(lat.n_arcs):
            out[int(lat.src[a])].append((lat.labels[a], int(lat.dst[a]), float(lat.ac[a])))
        by_src: list[list[tuple[int, str, float]]] = [[] for _ in range(lat.n_nodes)]
        children, ends = self.children, self.ends
        for u in range(lat.n_nodes):
            arcs: dict[tuple[int, str], float] = {}
            frontier = {(u, 0): 0.0}
            while frontier:
                nxt: dict[tuple[int, int], float] = {}
                for (v, t), s in frontier.items():
                    kids = children[t]
                    for lab, w, ac in out[v]:
                        c = kids.get(lab)
                        if c is None:
                            continue
                        key, val = (w, c), s + ac
                        old = nxt.get(key)
                        nxt[key] = val if old is None else logaddexp(old, val)
                for (w, c), s in nxt.items():
                    for word, score in ends[c]:
                        old = arcs.get((w, word))
                        arcs[(w, word)] = s + score if old is None else logaddexp(old, s + score)
                frontier = nxt
            by_src[u] = [(w, word, s) for (w, word), s in arcs.items()]
        return by_src


@dataclass(frozen=True)
class Recognition:
    """A word lattice (ends with a ``</s>`` arc) and its N-best word sequences (``</s>`` dropped),
    ranked by ``acoustic_scale * ac + lm_scale * lm`` (penalty included in ``ac``); ``nbest`` is
    empty when :func:`recognize` ran with ``n_best=0``."""

    word_lattice: Lattice
    nbest: list[tuple[tuple[str, ...], float]]
    acoustic_scale: float
    lm_scale: float
    word_insertion_penalty: float

    @property
    def best(self) -> tuple[str, ...]:
        if not self.nbest:
            raise ValueError(f"{self.word_lattice.name}: recognised with n_best=0, so there is no best "
                             "word sequence; recognise with n_best >= 1")
        return self.nbest[0][0]


def _check_labels(lat: Lattice) -> None:
    for lab in lat.labels:
        if lab != EPS and lab not in _PHONEMES:
            raise ValueError(f"{lat.name}: label {lab!r} is not a phoneme of the Julius inventory")


def recognize(phoneme_lattice: Lattice, lexicon: Mapping | Lexicon, lm: LanguageModel, *,
              acoustic_scale: float = 1.0, lm_scale: float = 1.0, word_insertion_penalty: float = 0.0,
              n_best: int = 10, beam: float | None = None) -> Recognition:
    """Word lattice and N-best of one phoneme lattice (module docstring, steps a-c).

    Words the LM gives probability 0 (outside its vocabulary) are not hypothesised.  ``beam``
    (log units, ``None`` = exact): at each phoneme-lattice node, LM states whose best partial
    score is more than ``beam`` below that node's best are not expanded.
    """
    if not acoustic_scale > 0:
        raise ValueError(f"acoustic_scale must be > 0 (the penalty is stored as penalty / acoustic_scale), "
                         f"got {acoustic_scale!r}")
    if n_best < 0:
        raise ValueError(f"n_best must be >= 0 (0: no N-best), got {n_best!r}")
    lex = lexicon if isinstance(lexicon, Lexicon) else Lexicon(lexicon)
    _check_labels(phoneme_lattice)
    lat = phoneme_lattice.remove_epsilons()
    word_lat = _compose(lat, lex.match(lat), lm, acoustic_scale, lm_scale, word_insertion_penalty, beam,
                        phoneme_lattice.name)
    best = [] if n_best == 0 else [
        (words[:-1] if words and words[-1] == EOS else words, score)
        for words, score in word_lat.nbest(n_best, acoustic_scale=acoustic_scale, lm_scale=lm_scale)]
    return Recognition(word_lattice=word_lat, nbest=best, acoustic_scale=acoustic_scale, lm_scale=lm_scale,
                       word_insertion_penalty=word_insertion_penalty)


def recognize_corpus(lattices, lexicon, lm, **kwargs) -> list[Recognition]:
    """:func:`recognize` for every lattice, with the lexicon trie built once."""
    lex = lexicon if isinstance(lexicon, Lexicon) else Lexicon(lexicon)
    return [recognize(lat, lex, lm, **kwargs) for lat in lattices]


_UNSPELLABLE = object()      # the "next state" of a word the LM gives probability 0


def _compose(lat: Lattice, by_src, lm, acoustic_scale, lm_scale, penalty, beam, name) -> Lattice:
    """Expand (node, LM state); arcs carry acoustic(+penalty) in ac and the LM log prob in lm."""
    states: list[dict] = [dict() for _ in range(lat.n_nodes)]    # per lattice node: LM state -> id
    vit: list[float] = []                                         # best partial score per composed node
    src, dst, labels, ac, lmv = [], [], [], [], []
    pen_ac = penalty / acoustic_scale
    steps: dict = {}                                   # (LM state, word) -> (log p, next state)

    def node_for(v: int, s) -> int:
        i = states[v].get(s)
        if i is None:
            i = states[v][s] = len(vit)
            vit.append(-math.inf)
        return i

    start = node_for(lat.start, lm.initial_state())
    vit[start] = 0.0
    for u in lat.topological_order:
        u = int(u)
        if not states[u] or not by_src[u]:
            continue
        top = max(vit[i] for i in states[u].values())
        for s, i in list(states[u].items()):
            if beam is not None and vit[i] < top - beam:
                continue
            for v, word, a in by_src[u]:
                key = (s, word)
                step = steps.get(key)            # computed once per pair
                if step is None:
                    lp = lm.logprob_state(word, s)
                    step = steps[key] = (lp, _UNSPELLABLE if lp == -math.inf else lm.next_state(s, word))
                lp, s2 = step
                if s2 is _UNSPELLABLE:
                    continue
                j = node_for(v, s2)
                src.append(i); dst.append(j); labels.append(word); ac.append(a + pen_ac); lmv.append(lp)
                score = vit[i] + acoustic_scale * a + lm_scale * lp + penalty
                if score > vit[j]:
                    vit[j] = score
    if not states[lat.end]:
        raise ValueError(f"{name}: no sequence of lexicon words spells a path of the lattice")
    final = len(vit)
    for s, i in states[lat.end].items():
        lp = lm.logprob_state(EOS, s)
        if lp > -math.inf:
            src.append(i); dst.append(final); labels.append(EOS); ac.append(0.0); lmv.append(lp)
    word_lat = Lattice(n_nodes=final + 1, src=src, dst=dst, labels=labels, ac=ac, lm=lmv,
                       start=start, end=final, name=name)
    return word_lat.subset(np.arange(word_lat.n_arcs))     # drop dead ends (pruned or unspellable)


# ---------------------------------------------------------------------- word -> syllable -> phoneme
def _chains(lat: Lattice, pieces_of, share: str) -> Lattice:
    """Replace every arc by a chain of arcs labelled ``pieces_of(arc)``.

    ``share="equal"`` divides ac and lm equally over the chain (Sec. 3.3.1); ``"first"`` puts the
    whole score on the first arc.  An empty chain becomes one epsilon arc.
    """
    src, dst, labels, ac, lmv = [], [], [], [], []
    n = lat.n_nodes
    src_l, dst_l, ac_l, lm_l = lat.src.tolist(), lat.dst.tolist(), lat.ac.tolist(), lat.lm.tolist()
    for a in range(lat.n_arcs):
        pieces = pieces_of(a) or (EPS,)
        k = len(pieces)
        nodes = [src_l[a]] + list(range(n, n + k - 1)) + [dst_l[a]]
        n += k - 1
        for i, lab in enumerate(pieces):
            if share == "equal":
                sa, sl = ac_l[a] / k, lm_l[a] / k
            else:
                sa, sl = (ac_l[a], lm_l[a]) if i == 0 else (0.0, 0.0)
            src.append(nodes[i]); dst.append(nodes[i + 1]); labels.append(lab)
            ac.append(sa); lmv.append(sl)
    return Lattice(n_nodes=n, src=src, dst=dst, labels=labels, ac=ac, lm=lmv, start=lat.start,
                   end=lat.end, name=lat.name)


def word_to_syllable_lattice(word_lattice: Lattice, lexicon: Mapping | Lexicon, syllabify=syllabify, *,
                             remove_epsilons: bool = True) -> Lattice:
    """Each word arc becomes a chain of syllable arcs (labels like ``"ko"``) that share the word
    arc's ``ac`` and ``lm`` equally (Sec. 3.3.1), so every path keeps its total score.

    ``</s>`` (and epsilon) arcs become epsilon arcs, folded into their neighbours by
    :meth:`Lattice.remove_epsilons` unless ``remove_epsilons=False``.
    """
    words = lexicon.words if isinstance(lexicon, Lexicon) else lexicon

    def pieces(a: int) -> tuple[str, ...]:
        lab = word_lattice.labels[a]
        if lab in (EOS, EPS):
            return ()
        if lab not in words:
            raise ValueError(f"{word_lattice.name}: word {lab!r} of arc {a} is not in the lexicon")
        phones = words[lab]
        phones = romaji_to_phonemes(phones) if isinstance(phones, str) else tuple(phones)
        return tuple(syllable_label(s) for s in syllabify(phones))

    out = _chains(word_lattice, pieces, "equal")
    return out.remove_epsilons() if remove_epsilons else out


def syllable_lattice_to_phoneme_lattice(lat: Lattice) -> Lattice:
    """Split each syllable arc (romaji label) into phoneme arcs; the score stays on the first."""

    def pieces(a: int) -> tuple[str, ...]:
        lab = lat.labels[a]
        if lab == EPS:
            return ()
        try:
            return romaji_to_phonemes(lab)
        except ValueError:
            raise ValueError(f"{lat.name}: label {lab!r} of arc {a} is not a romaji syllable") from None

    return _chains(lat, pieces, "first")


def recognition_kwargs(settings) -> dict:
    """The keyword arguments of :func:`recognize` from a ``RescamConfig.recognition`` section."""
    return {"acoustic_scale": settings.acoustic_scale, "lm_scale": settings.lm_scale,
            "word_insertion_penalty": settings.word_insertion_penalty, "n_best": settings.n_best}
