"""Location words glued to a concept-independent word, split by the concept they share.

Not in the paper. In Experiment II the segmenter often keeps the function word on the location
word ('seNpuuki nohidari' for 'seNpuuki no hidari'), and on the noisy lattices its own model
prefers that: at the last iteration of one trial every chain scores 'nohidari' 13 nats above
'no hidari' (``experiments/fragment_posterior.py --cell``, docs/rescam_o.md). The scenes that
say the other function word ('yori hidari') then give the same concept a second location word,
'hidari'. Concept learning has put both in one concept; the segmenter alone cannot know that.

:func:`glued_splits` reads the split off the concept learning's result. A location word ``w`` of
concept s is ``a + v`` (or ``v + a``) where

- ``v`` is another location word of the same concept s, and
- ``a`` stands alone as a word of the list in at least ``min_utterances`` utterances of each of
  at least two concepts: it is a concept-independent word (drawn from psi in eq. 21), like 'no' or
  'yori', not a piece of one location word ('hida' of 'hida ri', which the 'hidari' scenes say).

A long object word is never split: it is no scene's location word. :func:`split_glued` rewrites
every token of such a ``w`` in the list as its parts, and each scene's location word ``w`` as
``v``, for the final LM's corpus (``iterative.final_unglue``;
``rescam.inference.iterative.pooled_corpus``). Label-free: concepts are the blocks of the
partition point estimate, not sampled labels.

Two more steps (``iterative.final_unglue_scope``, ``iterative.final_object_words``):

- The free words may be counted over all K lists of the corpus (``split_glued(..., free=...)``):
  a list that glues 'no' onto every location word never says it alone, although the other lists
  do. The rest ``v`` must then be the location word of at least ``min_count`` scenes.
- :func:`merge_split` does the mirror for object words, by the categories of C^O (eqs. 17-21):
  an object word cut in two ('paso koN') is joined where one neighbour follows it in most of its
  scenes and belongs to its category (no free word, most of its utterances the category's).

    >>> sentences = [["tsukue", "nohidari"], ["terebi", "yori", "hidari"], ["no", "hidari"],
    ...              ["terebi", "no", "mae"], ["tsukue", "yori", "mae"]]
    >>> glued_splits(["nohidari", "hidari", "hidari", "mae", "mae"], [0, 0, 0, 1, 1], sentences, 1)
    {'nohidari': ('no', 'hidari')}
"""

from __future__ import annotations

from collections import Counter, defaultdict

__all__ = ["free_words", "glued_splits", "merge_split", "split_glued"]


def free_words(sentences, partition, min_utterances: int) -> set[str]:
    """Words that stand alone in at least ``min_utterances`` utterances of each of two blocks of
    ``partition`` (concepts, or object categories for :func:`merge_split`)."""
    counts: dict[str, dict[int, int]] = defaultdict(lambda: defaultdict(int))
    for words, c in zip(sentences, partition):
        for w in set(words):
            counts[w][int(c)] += 1
    return {w for w, by in counts.items() if sum(n >= min_utterances for n in by.values()) >= 2}


def _split(w: str, v: str) -> tuple[str, str] | None:
    """``w`` as ``(a, v)`` or ``(v, a)`` with a non-empty ``a``, or None."""
    if len(v) >= len(w):
        return None
    if w.endswith(v):
        return (w[:-len(v)], v)
    if w.startswith(v):
        return (v, w[len(v):])
    return None


def _check_lengths(words, partition, sentences, name: str = "location_words") -> None:
    """One word and one block per scene, one word sequence per scene; ``name``: the words' field."""
    if not len(words) == len(partition) == len(sentences):
        raise ValueError(f"{name}, partition, sentences: lengths {len(words)}, "
                         f"{len(partition)}, {len(sentences)} differ")


def _glued(location_words, partition, sentences, min_utterances: int, free=None,
           min_count: int = 0) -> dict[str, tuple[tuple[str, str], str]]:
    """Per glued location word ``w``: its parts and the part ``v`` that is the concept's word.
    ``free``: the concept-independent words (default: :func:`free_words` of this list);
    ``min_count``: the scenes of the concept that must have ``v`` as their location word."""
    _check_lengths(location_words, partition, sentences)
    free = free_words(sentences, partition, min_utterances) if free is None else free
    by_concept: dict[int, Counter] = defaultdict(Counter)
    for w, c in zip(location_words, partition):
        by_concept[int(c)][w] += 1
    found = {}
    for words in by_concept.values():
        for w in sorted(words):
            options = []
            for v in (v for v, n in words.items() if n >= min_count):
                parts = _split(w, v)
                if parts is not None and (parts[1] if parts[0] == v else parts[0]) in free:
                    options.append((len(v), v, parts))
            if options:     # the longest v: 'no' + 'hidari' before 'nohida' + 'ri'
                _, v, parts = max(options)
                found[w] = (parts, v)
    return found


def glued_splits(location_words, partition, sentences, min_utterances: int = 3, free=None,
                 min_count: int = 0) -> dict[str, tuple[str, str]]:
    """Per glued location word, its two parts (module docstring): ``location_words`` and
    ``partition`` per scene, ``sentences`` the list's word sequences; ``free`` and ``min_count``
    as in :func:`split_glued`."""
    found = _glued(location_words, partition, sentences, min_utterances, free, min_count)
    return {w: parts for w, (parts, _) in found.items()}


def _expand(w: str, found: dict) -> list[str]:
    """``w`` in its smallest parts; ends, as every part is shorter than the word it splits."""
    if w not in found:
        return [w]
    return [x for part in found[w][0] for x in _expand(part, found)]


def split_glued(sentences, location_words, partition, min_utterances: int = 3, free=None,
                min_count: int = 0):
    """The list with every glued location word split (:func:`glued_splits`): ``(sentences,
    location words, splits)``; a scene's location word ``w = a + v`` becomes ``v``.

    ``free``: the concept-independent words, where the caller counts them over more than this
    list (``iterative.final_unglue_scope = "lists"``: a word free in any of the K lists; default:
    :func:`free_words` of this list). ``min_count``: ``v`` must be the location word of at least
    that many scenes of the concept (0: any), so a stray ``v`` said once ('noma' of 'noma e')
    does not split a word the concept says often ('nomae' = 'no' + 'mae')."""
    found = _glued(location_words, partition, sentences, min_utterances, free, min_count)
    out = [[x for w in u for x in _expand(w, found)] for u in sentences]
    loc = []
    for w in location_words:
        while w in found:
            w = found[w][1]
        loc.append(w)
    return out, loc, {w: parts for w, (parts, _) in found.items()}


# ------------------------------------------------------------------ object words cut in two
def _neighbour(words: list[str], x: str, side: int) -> str | None:
    """The word after (``side`` 1) or before (-1) the first ``x`` of an utterance, or None."""
    if x not in words:
        return None
    i = words.index(x) + side
    return words[i] if 0 <= i < len(words) else None


def _cut_pairs(sentences, words, partition, min_utterances: int, free, exclude=frozenset()) -> set[tuple[str, str]]:
    """Adjacent pairs ``(left, right)`` that are one object word cut in two: ``x``, the object
    word of at least ``min_utterances`` scenes of a category, has the same neighbour ``y`` in at
    least ``min_utterances`` and at least half of them, and ``y`` belongs to the category: it is
    no free word, and at least half of the utterances that hold it are the category's ('koN' of
    'paso koN'; not 'no', a location word or a carrier word like 'bashowa', said in every
    category). Words in ``exclude`` (the location words) are never joined: a scene's glue can
    leave a location word only after one object word ('terebino mae')."""
    scenes_of: dict[tuple[int, str], list[int]] = defaultdict(list)
    blocks_of: dict[str, Counter] = defaultdict(Counter)    # word -> utterances per category
    for n, (w, c) in enumerate(zip(words, partition)):
        scenes_of[(int(c), w)].append(n)
        for y in set(sentences[n]):
            blocks_of[y][int(c)] += 1
    pairs = set()
    for (c, x), scenes in sorted(scenes_of.items()):
        if len(scenes) < min_utterances or x in exclude:
            continue
        best = []
        for side in (1, -1):
            nb = Counter(_neighbour(sentences[n], x, side) for n in scenes)
            nb.pop(None, None)
            if nb:
                y, count = nb.most_common(1)[0]
                best.append((count, side, y))
        if best:
            count, side, y = max(best)
            bound = y not in free and 2 * blocks_of[y][c] >= sum(blocks_of[y].values())
            if count >= min_utterances and 2 * count >= len(scenes) and bound and y != x and y not in exclude:
                pairs.add((x, y) if side == 1 else (y, x))
    return pairs


def _join(words: list[str], pairs: set[tuple[str, str]]) -> list[str]:
    """One left-to-right pass joining every adjacent pair in ``pairs``."""
    out, i = [], 0
    while i < len(words):
        if i + 1 < len(words) and (words[i], words[i + 1]) in pairs:
            out.append(words[i] + words[i + 1])
            i += 2
        else:
            out.append(words[i])
            i += 1
    return out


def merge_split(sentences, object_words, partition, min_utterances: int = 3, free=None, exclude=(),
                rounds: int = 3):
    """The list with object words that the segmenter cut in two joined again ('paso koN' ->
    'pasokoN'; :func:`_cut_pairs`): ``(sentences, object words, joined pairs)``.

    ``object_words`` and ``partition`` per scene (the object word w_{n z^O_n} and the category
    estimate from C^O, eqs. 17-21); ``free``: the words that stand alone in utterances of two
    categories (default: :func:`free_words` of this list over ``partition``); ``exclude``: words
    never joined (the list's location words). A scene's object
    word becomes the joined form where its utterance holds the pair. Up to ``rounds`` passes, so
    a word cut in three ('seN pu uki') is joined too. Not in the paper: the mirror of
    :func:`split_glued` for the object words of ``iterative.final_object_words``.

    >>> s = [["paso", "koN", "no", "mae"], ["paso", "koN", "yori", "migi"], ["paso", "koN", "no", "migi"],
    ...      ["terebi", "no", "mae"], ["terebi", "yori", "migi"], ["terebi", "no", "hidari"]]
    >>> out, obj, pairs = merge_split(s, ["paso"] * 3 + ["terebi"] * 3, [0, 0, 0, 1, 1, 1], 2)
    >>> out[0], obj[0], sorted(pairs)
    (['pasokoN', 'no', 'mae'], 'pasokoN', [('paso', 'koN')])
    """
    _check_lengths(object_words, partition, sentences, "object_words")
    out, obj, joined = [list(u) for u in sentences], list(object_words), set()
    for _ in range(rounds):
        this_free = free_words(out, partition, min_utterances) if free is None else free
        pairs = _cut_pairs(out, obj, partition, min_utterances, this_free, frozenset(exclude))
        if not pairs:
            break
        joined |= pairs
        for n, u in enumerate(out):
            new = _join(u, pairs)
            for a, b in pairs:
                if obj[n] in (a, b) and a + b in new and obj[n] not in new:
                    obj[n] = a + b
            out[n] = new
    return out, obj, joined
