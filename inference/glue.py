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

    >>> sentences = [["tsukue", "nohidari"], ["terebi", "yori", "hidari"], ["no", "hidari"],
    ...              ["terebi", "no", "mae"], ["tsukue", "yori", "mae"]]
    >>> glued_splits(["nohidari", "hidari", "hidari", "mae", "mae"], [0, 0, 0, 1, 1], sentences, 1)
    {'nohidari': ('no', 'hidari')}
"""

from __future__ import annotations

from collections import defaultdict

__all__ = ["glued_splits", "split_glued"]


def _free_words(sentences, partition, min_utterances: int) -> set[str]:
    """Words that stand alone in at least ``min_utterances`` utterances of each of two concepts."""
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


def _glued(location_words, partition, sentences, min_utterances: int) -> dict[str, tuple[tuple[str, str], str]]:
    """Per glued location word ``w``: its parts and the part ``v`` that is the concept's word."""
    if not len(location_words) == len(partition) == len(sentences):
        raise ValueError(f"location_words, partition, sentences: lengths {len(location_words)}, "
                         f"{len(partition)}, {len(sentences)} differ")
    free = _free_words(sentences, partition, min_utterances)
    by_concept: dict[int, set[str]] = defaultdict(set)
    for w, c in zip(location_words, partition):
        by_concept[int(c)].add(w)
    found = {}
    for words in by_concept.values():
        for w in sorted(words):
            options = []
            for v in words:
                parts = _split(w, v)
                if parts is not None and (parts[1] if parts[0] == v else parts[0]) in free:
                    options.append((len(v), v, parts))
            if options:     # the longest v: 'no' + 'hidari' before 'nohida' + 'ri'
                _, v, parts = max(options)
                found[w] = (parts, v)
    return found


def glued_splits(location_words, partition, sentences, min_utterances: int = 3) -> dict[str, tuple[str, str]]:
    """Per glued location word, its two parts (module docstring): ``location_words`` and
    ``partition`` per scene, ``sentences`` the list's word sequences."""
    return {w: parts for w, (parts, _) in _glued(location_words, partition, sentences, min_utterances).items()}


def _expand(w: str, found: dict) -> list[str]:
    """``w`` in its smallest parts; ends, as every part is shorter than the word it splits."""
    if w not in found:
        return [w]
    return [x for part in found[w][0] for x in _expand(part, found)]


def split_glued(sentences, location_words, partition, min_utterances: int = 3):
    """The list with every glued location word split (:func:`glued_splits`): ``(sentences,
    location words, splits)``; a scene's location word ``w = a + v`` becomes ``v``."""
    found = _glued(location_words, partition, sentences, min_utterances)
    out = [[x for w in u for x in _expand(w, found)] for u in sentences]
    loc = []
    for w in location_words:
        while w in found:
            w = found[w][1]
        loc.append(w)
    return out, loc, {w: parts for w, (parts, _) in found.items()}
