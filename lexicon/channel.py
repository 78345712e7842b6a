"""A substitution channel between the segmenter's words and the lattices' spellings.

The word model of ``pitman_yor.py`` generates the *spelling* it sees: a misrecognised
'hidadi' is a word type of its own, unrelated to 'hidari'.  Under the simulated recognizer
(PER 0.2) a long word comes through intact in a minority of its tokens, and the segmenter then
prefers a fragment that the variants share ('hi' + 'dari', 'dadi', ...) to the whole word
(docs/algorithm1.md, "Why the rest fail").  Elsner, Goldwater & Eisenstein (2012, "Bootstrapping
a unified model of lexical and phonetic acquisition") let the segmenter's words be *intended*
forms with a channel to their surface forms.  This module is the smallest form of that idea on
our segment tables: besides each segment's own spelling s, the segment may stand for an
intended word w that differs from s in one unit,

    weight(w | s) = 1          if w = s,
                    eps        if w != s, |w| = |s| >= min_units, the two differ in exactly one
                               unit, and those two units are one phoneme apart,

where w must itself occur as a segment in at least ``min_utterances`` lattices (an intended
word is something the corpus says, not any string) and in more lattices than s does, and at
most ``variants`` such w per segment are kept, the most widespread first.  The channel points
from the rarer spelling to the commoner one only: a symmetric one lets a chain settle in the
mode where every 'hidari' is read as the rarer 'hidadi' (each token pays eps, but leaving the
mode one utterance at a time costs a new word type each step; we saw one chain in four stay
there on a toy corpus).  Each (segment, w) pair becomes one more segment
with the same nodes, word w and acoustic score ``ac + log eps``.  The blocked sampler
(``ffbs.py``) and the type moves then sum over the intended words exactly as over any other
segments: nothing in them changes, and the lists hold intended words.

With ``deletion_share > 0`` the channel also covers one deleted phoneme that was a unit of its
own (a vowel or 'N'): s may stand for a w one unit longer, at the same weight eps, when deleting
one such unit of w gives s ('shiro' for 'ushiro', 'seNpuki' for 'seNpuuki').  The rule for which
way it points differs here: when the deleted unit is w's first or last, s is a substring of w and
every lattice that has w has s too, so "w in more lattices" never holds.  The condition is instead
that w is in at least ``deletion_share`` times as many lattices as s: the fragment is mostly said
inside the whole word.  The same rule applies to inner deletions, where s is not a substring.

With ``two_edit_units = k > 0`` a spelling of at least k units may also stand for a commoner w
that differs from it in two units, both pairs close, at weight eps ** 2: a long word under PER
0.2 often carries two errors.  A spelling's one-unit words come before its two-unit words.
With ``insertions`` a spelling may also stand for a commoner w one unit shorter, at weight eps,
when deleting one of its one-phoneme units gives w ('pasokooN' or 'pasokoNo' for 'pasokoN',
'usshiro' for 'ushiro'; not 'pasokoto', whose extra unit is two phonemes): the recognizer
inserts a phoneme as often as it deletes one (``recognizer.insertion_share``), and a syllable
lattice turns an inserted vowel, or a consonant before another consonant, into a unit of its
own.  w must be in more lattices than s, as for substitutions (when the inserted unit is s's
first or last, w is a substring of s and in at least as many lattices anyway).
The final recognition's variants (below) are one substituted or deleted unit only.

The weights are not normalised over surfaces (like the lattices' acoustic scores, only their
ratios along competing paths matter); ``eps`` is the price of one substituted unit relative
to reading the spelling as it is.  ``eps = 0`` (the default) adds nothing.

The same channel can serve recognition (:func:`pronunciation_variants`): Algorithm 1's final
step (Fig. 4C) recognises with the lexicon alone, and a lattice that spells 'hideri' then has no
word for it but the syllables 'hi de ri'.  With ``iterative.final_channel`` every lexicon word
that the selected list says in at least ``min_utterances`` sentences gets, as extra
pronunciations at weight ``eps``, the spellings one close unit away that the list says in fewer
sentences, at most ``variants`` words per spelling, the most widespread first.

Example::

    >>> import numpy as np
    >>> close = close_units([("h", "i"), ("f", "i"), ("d", "a")])
    >>> close.astype(int).tolist()
    [[0, 1, 0], [1, 0, 0], [0, 0, 0]]
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass

import numpy as np
from rapidfuzz.distance import Levenshtein

from rescam.lexicon.phonemes import romaji_to_phonemes, syllabify
from rescam.lexicon.segments import CorpusSegments, Vocabulary, assemble


@dataclass(frozen=True)
class ChannelSettings:
    """The channel's parameters (config keys ``segmentation.channel_*``)."""

    eps: float = 0.0            # weight of reading a segment as a one-unit variant (0: off)
    variants: int = 4           # intended words per segment, at most
    min_utterances: int = 3     # lattices an intended word must occur in as a segment
    min_units: int = 2          # shortest segment (in units) that may stand for another word
    deletion_share: float = 0.0  # deletions: w in >= this share of the lattices of s (0: no deletions)
    two_edit_units: int = 0     # spellings of at least this many units may differ in two units (0: never)
    insertions: bool = False    # a spelling may stand for w with one one-phoneme unit fewer

    def __post_init__(self) -> None:
        checks = {"channel_eps": (self.eps, 0.0 <= self.eps < 1.0), "channel_variants": (self.variants, self.variants >= 1),
                  "channel_min_utterances": (self.min_utterances, self.min_utterances >= 1),
                  "channel_min_units": (self.min_units, self.min_units >= 1),
                  "channel_deletion_share": (self.deletion_share, 0.0 <= self.deletion_share <= 1.0),
                  "channel_two_edit_units": (self.two_edit_units, self.two_edit_units == 0 or self.two_edit_units >= 2)}
        for name, (value, ok) in checks.items():
            if not ok:
                raise ValueError(f"segmentation.{name}: invalid value {value!r}")
        for name, value in (("channel_deletion_share", self.deletion_share), ("channel_two_edit_units", self.two_edit_units),
                            ("channel_insertions", self.insertions)):
            if value > 0 and self.eps == 0:
                raise ValueError(f"segmentation.{name}: needs the channel's weight, segmentation.channel_eps > 0")

    @property
    def active(self) -> bool:
        return self.eps > 0.0


def close_units(unit_phonemes) -> np.ndarray:
    """bool [U, U]: units whose phoneme strings are one edit (Levenshtein) apart."""
    ph = [tuple(p) for p in unit_phonemes]
    n = len(ph)
    out = np.zeros((n, n), bool)
    for i in range(n):
        for j in range(i + 1, n):
            out[i, j] = out[j, i] = Levenshtein.distance(ph[i], ph[j]) == 1
    return out


def channel_closeness(units, unit_phonemes=None) -> np.ndarray:
    """The channel's unit pairs (:func:`close_units`): by the units' phoneme strings when given
    (syllables), else every two distinct units (phoneme units are one phoneme apart)."""
    if unit_phonemes is None:
        return ~np.eye(len(units), dtype=bool)
    if len(unit_phonemes) != len(units):
        raise ValueError(f"unit_phonemes: {len(unit_phonemes)} phoneme strings for {len(units)} units")
    return close_units(unit_phonemes)


def single_phoneme_units(units, unit_phonemes=None) -> np.ndarray:
    """bool [U]: units that are one phoneme, the units whose deletion is one phoneme deleted (with
    phoneme units, all of them)."""
    if unit_phonemes is None:
        return np.ones(len(units), bool)
    return np.array([len(tuple(p)) == 1 for p in unit_phonemes], bool)


def _segment_utterance(corpus: CorpusSegments) -> np.ndarray:
    """int [S]: the utterance of every segment."""
    return np.repeat(np.arange(corpus.n_utterances), np.diff(corpus.seg_off))


def utterance_counts(corpus: CorpusSegments, n_words: int) -> np.ndarray:
    """int [n_words]: in how many lattices each word occurs as a segment."""
    pairs = np.unique(corpus.seg_word.astype(np.int64) * corpus.n_utterances + _segment_utterance(corpus))
    return np.bincount(pairs // corpus.n_utterances, minlength=n_words)


def _padded_units(vocab: Vocabulary, words: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(units [len(words), width] padded with -1, lengths) of the given word ids."""
    w_off, w_units = vocab.arrays()
    lens = w_off[words + 1] - w_off[words]
    inside = np.arange(width)[None, :] < lens[:, None]
    out = np.full((len(words), width), -1, np.int64)
    out[inside] = w_units[(w_off[words][:, None] + np.arange(width)[None, :])[inside]]
    return out, lens


def _equal_rows(rs: np.ndarray, rc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(i, j) of every pair of equal rows rs[i] == rc[j]: each row (units >= 0, pad -1, mask -2)
    becomes one int64 key, and the keys are matched by sorting."""
    rows = np.concatenate([rs, rc]) + 2
    base = int(rows.max(initial=0)) + 1
    if base ** rows.shape[1] >= 2 ** 62:
        raise ValueError(f"channel: {rows.shape[1]} units of {base} kinds do not fit one int64 key")
    key = rows @ (base ** np.arange(rows.shape[1], dtype=np.int64))
    ks, kc = key[:len(rs)], key[len(rs):]
    order = np.argsort(kc, kind="stable")
    lo, hi = np.searchsorted(kc[order], ks, "left"), np.searchsorted(kc[order], ks, "right")
    reps = hi - lo
    si = np.repeat(np.arange(len(rs)), reps)
    ci = order[np.repeat(lo, reps) + np.arange(reps.sum()) - np.repeat(np.cumsum(reps) - reps, reps)]
    return si, ci


def _one_unit_pairs(segs, us, ls, cands, uc, lc, i: int, close: np.ndarray, counts: np.ndarray):
    """(s, w) pairs of spellings and intended words that differ at unit i only, in close units, w
    said in more lattices.  Rows are keyed by their spelling with unit i masked."""
    ms, mc = ls > i, lc > i
    rs, rc = us[ms].copy(), uc[mc].copy()
    rs[:, i] = rc[:, i] = -2                               # the masked unit
    si, ci = _equal_rows(rs, rc)
    S, C, s_unit, c_unit = segs[ms], cands[mc], us[ms, i], uc[mc, i]
    keep = (counts[C[ci]] > counts[S[si]]) & close[s_unit[si], c_unit[ci]]
    return S[si[keep]], C[ci[keep]]


def _two_unit_pairs(segs, us, ls, cands, uc, lc, i: int, j: int, close: np.ndarray, counts: np.ndarray,
                    min_len: int):
    """(s, w) pairs of spellings of at least ``min_len`` units that differ from w at units i and j,
    both in close units, w said in more lattices."""
    ms, mc = (ls > j) & (ls >= min_len), (lc > j) & (lc >= min_len)
    rs, rc = us[ms].copy(), uc[mc].copy()
    rs[:, [i, j]] = rc[:, [i, j]] = -2
    si, ci = _equal_rows(rs, rc)
    S, C, us_, uc_ = segs[ms][si], cands[mc][ci], us[ms][si], uc[mc][ci]
    keep = (counts[C] > counts[S]) & close[us_[:, i], uc_[:, i]] & close[us_[:, j], uc_[:, j]]
    return S[keep], C[keep]


def _without_single_unit(rows: np.ndarray, lens: np.ndarray, i: int, single: np.ndarray):
    """(mask, shorter rows): the rows of at least 2 units whose unit i is a one-phoneme unit, with
    that unit deleted and the row padded back to its width (the key of a deletion or insertion)."""
    m = (lens > i) & (lens >= 2)
    m[m] = single[rows[m, i]]
    return m, np.concatenate([np.delete(rows[m], i, axis=1), np.full((int(m.sum()), 1), -1)], axis=1)


def _deletion_pairs(segs, us, cands, uc, lc, i: int, single: np.ndarray, counts: np.ndarray,
                    share: float):
    """(s, w) pairs where deleting w's unit i, a one-phoneme unit, gives s, and w is said in at
    least ``share`` times the lattices that say s."""
    mc, rc = _without_single_unit(uc, lc, i, single)
    si, ci = _equal_rows(us, rc)
    S, C = segs[si], cands[mc][ci]
    keep = counts[C] >= share * counts[S]
    return S[keep], C[keep]


def _insertion_pairs(segs, us, ls, cands, uc, i: int, single: np.ndarray, counts: np.ndarray):
    """(s, w) pairs where deleting s's unit i, a one-phoneme unit, gives w, and w is said in more
    lattices than s (the mirror of :func:`_deletion_pairs`)."""
    ms, rs = _without_single_unit(us, ls, i, single)     # w's own length is the candidates' (min_units)
    si, ci = _equal_rows(rs, uc)
    S, C = segs[ms][si], cands[ci]
    keep = counts[C] > counts[S]
    return S[keep], C[keep]


def variant_table(corpus: CorpusSegments, vocab: Vocabulary, close: np.ndarray, settings: ChannelSettings,
                  single: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(off [len(vocab) + 1], flat, edits): the intended words of spelling s are
    flat[off[s]:off[s + 1]], each ``edits`` units away (1, or 2 with ``two_edit_units``).
    ``single`` (:func:`single_phoneme_units`) is needed for deletions and insertions."""
    n = len(vocab)
    counts = utterance_counts(corpus, n)
    lens = np.diff(vocab.arrays()[0][:n + 1])
    segs = np.unique(corpus.seg_word)
    segs = segs[lens[segs] >= settings.min_units]
    cands = np.flatnonzero((counts >= settings.min_utterances) & (lens >= settings.min_units))
    s_all, w_all, e_all = np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64)
    if len(segs) and len(cands):
        width = int(max(lens[segs].max(), lens[cands].max()))
        us, ls = _padded_units(vocab, segs, width)
        uc, lc = _padded_units(vocab, cands, width)
        # two words that differ in exactly one unit agree everywhere else, at that one position
        pairs = [_one_unit_pairs(segs, us, ls, cands, uc, lc, i, close, counts) for i in range(width)]
        if (settings.deletion_share > 0 or settings.insertions) and single is None:
            raise ValueError("variant_table: deletions and insertions (channel_deletion_share > 0, "
                             "channel_insertions) need the single-phoneme units")
        if settings.deletion_share > 0:
            pairs += [_deletion_pairs(segs, us, cands, uc, lc, i, single, counts, settings.deletion_share)
                      for i in range(width)]
        if settings.insertions:
            pairs += [_insertion_pairs(segs, us, ls, cands, uc, i, single, counts) for i in range(width)]
        n_one = len(pairs)
        if settings.two_edit_units:
            pairs += [_two_unit_pairs(segs, us, ls, cands, uc, lc, i, j, close, counts, settings.two_edit_units)
                      for i in range(width) for j in range(i + 1, width)]
        s_all = np.concatenate([p[0] for p in pairs]).astype(np.int64)
        w_all = np.concatenate([p[1] for p in pairs]).astype(np.int64)
        e_all = np.concatenate([np.full(len(p[0]), 1 if k < n_one else 2, np.int64) for k, p in enumerate(pairs)])
        # a w with two equal one-phoneme units side by side ('uu') gives the same s by either deletion
        s_all, first = np.unique(np.stack([s_all, w_all]), axis=1, return_index=True)
        s_all, w_all, e_all = s_all[0], s_all[1], e_all[first]
    # per spelling, the closest and then the most widespread intended words first; ties by id,
    # so the table is deterministic
    order = np.lexsort((w_all, -counts[w_all], e_all, s_all))
    s_all, w_all, e_all = s_all[order], w_all[order], e_all[order]
    keep = np.arange(len(s_all)) - np.searchsorted(s_all, s_all, "left") < settings.variants
    s_all, w_all, e_all = s_all[keep], w_all[keep], e_all[keep]
    off = np.concatenate([[0], np.cumsum(np.bincount(s_all, minlength=n))]).astype(np.int64)
    return off, w_all, e_all


def add_channel(corpus: CorpusSegments, vocab: Vocabulary, close: np.ndarray,
                settings: ChannelSettings, single: np.ndarray | None = None) -> CorpusSegments:
    """The segment table with one extra segment per (segment, intended variant) pair."""
    if not settings.active:
        return corpus
    off, flat, edits = variant_table(corpus, vocab, close, settings, single)
    reps = off[corpus.seg_word + 1] - off[corpus.seg_word]
    src = np.repeat(np.arange(len(corpus.seg_word)), reps)             # the segment each copy reads
    rank = np.arange(len(src)) - np.repeat(np.cumsum(reps) - reps, reps)
    extra_word = flat[off[corpus.seg_word[src]] + rank]
    extra_edits = edits[off[corpus.seg_word[src]] + rank]
    utt = _segment_utterance(corpus)
    start = np.concatenate([corpus.seg_start, corpus.seg_start[src]])
    end = np.concatenate([corpus.seg_end, corpus.seg_end[src]])
    word = np.concatenate([corpus.seg_word, extra_word])
    ac = np.concatenate([corpus.seg_ac, corpus.seg_ac[src] + extra_edits * np.log(settings.eps)])   # eps per unit
    u_all = np.concatenate([utt, utt[src]])
    # by utterance, then start node (the layout ffbs.sweep reads); the originals keep their order
    order = np.lexsort((np.arange(len(word)), start, u_all))
    per_utt = np.bincount(u_all, minlength=corpus.n_utterances)
    return assemble(corpus.n_nodes, corpus.longest, corpus.names, per_utt,
                    start[order], end[order], word[order], ac[order])


def pronunciation_variants(sentences, unit_phonemes, settings: ChannelSettings) -> dict[str, list[tuple[str, ...]]]:
    """Recognition's side of the channel: word -> the phoneme strings that may also stand for it.

    ``sentences``: the word sequences the lexicon was learned from (Algorithm 1's selected list);
    ``unit_phonemes``: the unit inventory (the syllables) as phoneme tuples.  A word w with at
    least ``min_units`` units, said in at least ``min_utterances`` sentences, may be read from
    each spelling s that replaces one of its units by a close one (:func:`close_units`), if the
    sentences say s in fewer sentences than w; each s keeps its ``variants`` most widespread
    words.  The same rules as :func:`variant_table`, with the selected list in place of the
    lattices.  Words whose syllables are not in the inventory get none.  With
    ``deletion_share > 0`` also the spellings that drop one one-phoneme unit of w, if w is said
    in at least ``deletion_share`` times the sentences that say that spelling."""
    if not settings.active:
        return {}
    inventory = [tuple(p) for p in unit_phonemes]
    index = {p: i for i, p in enumerate(inventory)}
    near = [np.flatnonzero(row) for row in close_units(inventory)]
    counts = Counter(w for sent in sentences for w in set(sent))     # sentences that say w
    cand: dict[tuple[str, ...], list[str]] = defaultdict(list)
    for w in sorted(counts):
        units = syllabify(romaji_to_phonemes(w))
        if counts[w] < settings.min_utterances or len(units) < settings.min_units \
                or any(u not in index for u in units):
            continue
        for i, u in enumerate(units):
            for j in near[index[u]]:
                spelling = sum(units[:i], ()) + inventory[j] + sum(units[i + 1:], ())
                if counts["".join(spelling)] < counts[w]:
                    cand[spelling].append(w)
            if settings.deletion_share > 0 and len(u) == 1 and len(units) > settings.min_units:
                spelling = sum(units[:i], ()) + sum(units[i + 1:], ())
                if counts[w] >= settings.deletion_share * counts["".join(spelling)] and w not in cand[spelling]:
                    cand[spelling].append(w)
    out: dict[str, list[tuple[str, ...]]] = defaultdict(list)
    for spelling, words in sorted(cand.items()):
        for w in sorted(words, key=lambda w: (-counts[w], w))[:settings.variants]:
            out[w].append(spelling)
    return dict(out)


__all__ = ["ChannelSettings", "channel_closeness", "close_units", "utterance_counts", "variant_table", "add_channel",
           "pronunciation_variants"]
