"""N-gram language models for recognition (paper Sec. 3.3.1 and 3.3.4).

Every model answers ``logprob(word, history)`` -- the natural-log probability of ``word`` (a
vocabulary word or :data:`EOS`) after the preceding tokens ``history`` -- and has ``vocab`` and
``order``.  A history is the tuple of words said so far in the sentence; the model pads it on the
left with :data:`BOS` up to ``order - 1`` tokens, so ``()`` is the sentence start.

For composition with a lattice the models also expose *states*: ``initial_state()``,
``next_state(state, word)`` and ``logprob_state(word, state)``.  A state is the longest suffix of
the padded history that the model has seen as a context; histories that the model cannot tell
apart share a state, which keeps the composed word lattice small (exact, not an approximation:
an unseen context backs off to exactly the distribution of its seen suffix).

* :class:`UniformLM` -- the initial model, every syllable equally likely (Sec. 3.3.1, 5.1).
* :class:`KneserNeyLM` -- interpolated Kneser-Ney (the default smoothing).
* :class:`WittenBellLM` -- interpolated Witten-Bell.
* :class:`ClassNGramLM` -- class n-gram of Sec. 3.3.4: the location words form one class.

Both smoothed models end their recursion in a uniform distribution over ``vocab`` plus ``</s>``,
so every word of the given vocabulary has probability > 0 even if it never occurred.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping
from typing import Protocol, runtime_checkable

__all__ = ["BOS", "EOS", "LanguageModel", "UniformLM", "KneserNeyLM", "WittenBellLM", "ClassNGramLM",
           "fit_lm", "lm_from_config", "sentence_logprob"]

BOS = "<s>"
EOS = "</s>"


@runtime_checkable
class LanguageModel(Protocol):
    """What recognition needs from a language model."""

    vocab: tuple[str, ...]
    order: int

    def logprob(self, word: str, history: tuple[str, ...] = ()) -> float: ...

    def initial_state(self): ...

    def next_state(self, state, word: str): ...

    def logprob_state(self, word: str, state) -> float: ...


def _sentences(sentences) -> list[tuple[str, ...]]:
    """Sentences as word tuples; a string is split on whitespace."""
    out = []
    for i, s in enumerate(sentences):
        words = tuple(s.split()) if isinstance(s, str) else tuple(s)
        for w in words:
            if w in (BOS, EOS):
                raise ValueError(f"sentences[{i}]: {w!r} is reserved for the sentence boundary")
        out.append(words)
    return out


def _vocab(sentences: list[tuple[str, ...]], vocab: Iterable[str] | None) -> tuple[str, ...]:
    """The given vocabulary plus every training word, in first-seen order."""
    seen = dict.fromkeys(vocab or ())
    for s in sentences:
        seen.update(dict.fromkeys(s))
    for w in (BOS, EOS):
        if w in seen:
            raise ValueError(f"vocab: {w!r} is reserved for the sentence boundary")
    return tuple(seen)


def sentence_logprob(lm: LanguageModel, words) -> float:
    """log p(words, </s>) under ``lm``."""
    state, total = lm.initial_state(), 0.0
    for w in tuple(words) + (EOS,):
        total += lm.logprob_state(w, state)
        if w != EOS:
            state = lm.next_state(state, w)
    return total


class _StatefulLM:
    """Shared history/state handling; subclasses implement ``_prob(word, context)``."""

    order: int
    vocab: tuple[str, ...]

    def _init_cache(self) -> None:
        self._cache: dict = {}
        self._targets = frozenset(self.vocab) | {EOS}

    def _seen(self, context: tuple[str, ...]) -> bool:
        raise NotImplementedError

    def _prob(self, word: str, context: tuple[str, ...]) -> float:
        raise NotImplementedError

    def _reduce(self, context: tuple[str, ...]) -> tuple[str, ...]:
        """Longest suffix of ``context`` seen as a context (its predictions are identical)."""
        while context and not self._seen(context):
            context = context[1:]
        return context

    def initial_state(self) -> tuple[str, ...]:
        return self._reduce((BOS,) * (self.order - 1))

    def state(self, history: tuple[str, ...]) -> tuple[str, ...]:
        n = self.order - 1
        if n == 0:
            return ()
        padded = ((BOS,) * n + tuple(history))[-n:]
        return self._reduce(padded)

    def next_state(self, state: tuple[str, ...], word: str) -> tuple[str, ...]:
        n = self.order - 1
        return self._reduce((state + (word,))[-n:]) if n else ()

    def logprob_state(self, word: str, state: tuple[str, ...]) -> float:
        key = (word, state)
        lp = self._cache.get(key)
        if lp is None:
            p = self._prob(word, state) if word in self._targets else 0.0
            lp = math.log(p) if p > 0 else -math.inf
            self._cache[key] = lp
        return lp

    def logprob(self, word: str, history: tuple[str, ...] = ()) -> float:
        """log p(word | history); -inf for a word outside ``vocab`` (and not ``</s>``)."""
        return self.logprob_state(word, self.state(history))


class UniformLM(_StatefulLM):
    """p(w) = 1 / (|vocab| + 1) for every word and ``</s>``: the initial LM of Sec. 3.3.1."""

    def __init__(self, vocab: Iterable[str]):
        self.vocab = _vocab([], vocab)
        if not self.vocab:
            raise ValueError("vocab: a language model needs at least one word")
        self.order = 1
        self._init_cache()

    def _seen(self, context) -> bool:
        return False

    def _prob(self, word, context) -> float:
        return 1.0 / (len(self.vocab) + 1)


class _CountedLM(_StatefulLM):
    """Counts of every order from sentences padded with ``order - 1`` ``<s>`` and one ``</s>``."""

    def _count(self, sentences: list[tuple[str, ...]], order: int, vocab) -> None:
        if isinstance(order, bool) or not isinstance(order, int) or order < 1:
            raise ValueError(f"order must be an int >= 1, got {order!r}")
        self.order = order
        self.vocab = _vocab(sentences, vocab)
        if not self.vocab:
            raise ValueError("vocab: a language model needs at least one word")
        # counts[k][context][word] for contexts of length k = 0 .. order-1
        counts = [defaultdict(lambda: defaultdict(int)) for _ in range(order)]
        for s in sentences:
            padded = (BOS,) * (order - 1) + s + (EOS,)
            for i in range(order - 1, len(padded)):
                for k in range(order):
                    counts[k][padded[i - k:i]][padded[i]] += 1
        self.counts = [{c: dict(ws) for c, ws in level.items()} for level in counts]
        self._n_targets = len(self.vocab) + 1          # the uniform floor covers vocab and </s>
        self._init_cache()

    def _seen(self, context) -> bool:
        return context in self.counts[len(context)]


class KneserNeyLM(_CountedLM):
    """Interpolated Kneser-Ney (Chen & Goodman 1998) with one absolute discount ``D``.

    Highest order (context ``h`` of ``order - 1`` words) with raw counts ``c``::

        p(w | h) = max(c(h w) - D, 0) / c(h) + D * N1+(h .) / c(h) * p_lower(w | h')

    Lower orders use continuation counts ``N1+(. h' w)`` (the number of distinct words seen
    before ``h' w``) in the same formula, and the unigram level interpolates with the uniform
    distribution over ``vocab`` + ``</s>``.  An unseen context backs off entirely to ``h'``.
    Sentences are padded with ``order - 1`` ``<s>``, so every n-gram has a full-length context.
    """

    def __init__(self):
        raise TypeError("use KneserNeyLM.fit(sentences, order=..., discount=..., vocab=...)")

    @classmethod
    def fit(cls, sentences, order: int = 3, discount: float = 0.75, vocab: Iterable[str] | None = None) -> "KneserNeyLM":
        if not 0.0 < discount <= 1.0:
            raise ValueError(f"discount must be in (0, 1], got {discount!r}")
        self = object.__new__(cls)
        self.discount = float(discount)
        self._count(_sentences(sentences), order, vocab)
        self._continuation()
        return self

    def _continuation(self) -> None:
        """N1+(. h w) for the lower orders, from the distinct left extensions of each n-gram."""
        cont = [defaultdict(lambda: defaultdict(int)) for _ in range(self.order - 1)]
        for k in range(1, self.order):
            for ctx, words in self.counts[k].items():
                for w in words:
                    cont[k - 1][ctx[1:]][w] += 1
        self.tables = [{c: dict(ws) for c, ws in level.items()} for level in cont] + [self.counts[-1]]
        # per-context totals and number of distinct followers
        self._totals = [{c: (sum(ws.values()), len(ws)) for c, ws in level.items()} for level in self.tables]

    def _seen(self, context) -> bool:
        return context in self.tables[len(context)]

    def _prob(self, word, context) -> float:
        lower = (self._prob(word, context[1:]) if context
                 else 1.0 / self._n_targets)
        table = self.tables[len(context)].get(context)
        if table is None:
            return lower
        total, types = self._totals[len(context)][context]
        d = self.discount
        return max(table.get(word, 0) - d, 0.0) / total + d * types / total * lower


class WittenBellLM(_CountedLM):
    """Interpolated Witten-Bell (Witten & Bell 1991) on raw counts::

        p(w | h) = (c(h w) + N1+(h .) * p_lower(w | h')) / (c(h) + N1+(h .))

    ending in the uniform distribution over ``vocab`` + ``</s>``; unseen contexts back off.
    """

    def __init__(self):
        raise TypeError("use WittenBellLM.fit(sentences, order=..., vocab=...)")

    @classmethod
    def fit(cls, sentences, order: int = 3, vocab: Iterable[str] | None = None) -> "WittenBellLM":
        self = object.__new__(cls)
        self._count(_sentences(sentences), order, vocab)
        self._totals = [{c: (sum(ws.values()), len(ws)) for c, ws in level.items()} for level in self.counts]
        return self

    def _prob(self, word, context) -> float:
        lower = (self._prob(word, context[1:]) if context
                 else 1.0 / self._n_targets)
        table = self.counts[len(context)].get(context)
        if table is None:
            return lower
        total, types = self._totals[len(context)][context]
        return (table.get(word, 0) + types * lower) / (total + types)


SMOOTHINGS = {"kneser_ney": KneserNeyLM, "witten_bell": WittenBellLM}


def fit_lm(sentences, order: int = 3, smoothing: str = "kneser_ney", vocab=None, discount: float = 0.75):
    """A word n-gram with the named smoothing (``kneser_ney`` or ``witten_bell``)."""
    if smoothing == "kneser_ney":
        return KneserNeyLM.fit(sentences, order=order, discount=discount, vocab=vocab)
    if smoothing == "witten_bell":
        return WittenBellLM.fit(sentences, order=order, vocab=vocab)
    raise ValueError(f"smoothing must be one of {', '.join(SMOOTHINGS)}, got {smoothing!r}")


class ClassNGramLM:
    """Class n-gram of Sec. 3.3.4: ``p(w | h) = p(class(w) | class history) * p(w | class(w))``.

    ``word_to_class`` maps the words of a shared class (the location words; later also the object
    words) to a class name; every other word is its own class (named by the word).  The class
    sequence model is a word n-gram over class names (``smoothing``), and the emission
    ``p(w | c)`` is the relative frequency of ``w`` among the training tokens of ``c`` with
    ``emission_alpha`` added to every member, so members that never occurred keep some mass.
    A state is the class n-gram's state, so all members of a class lead to the same state.
    """

    def __init__(self):
        raise TypeError("use ClassNGramLM.fit(sentences, word_to_class, ...)")

    @classmethod
    def fit(cls, sentences, word_to_class: Mapping[str, str], order: int = 3, smoothing: str = "kneser_ney",
            vocab: Iterable[str] | None = None, emission_alpha: float = 0.1,
            discount: float = 0.75) -> "ClassNGramLM":
        if not emission_alpha > 0:
            raise ValueError(f"emission_alpha must be > 0, got {emission_alpha!r}")
        sentences = _sentences(sentences)
        self = object.__new__(cls)
        self.vocab = _vocab(sentences, tuple(vocab or ()) + tuple(word_to_class))
        self.word_to_class = {w: word_to_class.get(w, w) for w in self.vocab}
        self._check_classes()
        members: dict[str, list[str]] = defaultdict(list)
        for w, c in self.word_to_class.items():
            members[c].append(w)
        counts: dict[str, int] = defaultdict(int)
        for s in sentences:
            for w in s:
                counts[w] += 1
        self.emission = {}
        for c, ws in members.items():
            total = sum(counts[w] for w in ws) + emission_alpha * len(ws)
            for w in ws:
                self.emission[w] = math.log((counts[w] + emission_alpha) / total)
        class_sents = [tuple(self.word_to_class[w] for w in s) for s in sentences]
        self.classes = tuple(members)
        self.base = fit_lm(class_sents, order=order, smoothing=smoothing, vocab=self.classes, discount=discount)
        self.order = self.base.order
        return self

    def _check_classes(self) -> None:
        for w, c in self.word_to_class.items():
            if c in (BOS, EOS):
                raise ValueError(f"word_to_class[{w!r}]: {c!r} is reserved for the sentence boundary")
            if c != w and c in self.word_to_class:
                raise ValueError(f"word_to_class[{w!r}]: class name {c!r} is also a word; "
                                 "name shared classes apart from words (e.g. '<LOC>')")

    def initial_state(self):
        return self.base.initial_state()

    def state(self, history: tuple[str, ...]):
        return self.base.state(tuple(self.word_to_class.get(w, w) for w in history))

    def next_state(self, state, word: str):
        return self.base.next_state(state, self.word_to_class[word])

    def logprob_state(self, word: str, state) -> float:
        if word == EOS:
            return self.base.logprob_state(EOS, state)
        if word not in self.emission:
            return -math.inf
        return self.base.logprob_state(self.word_to_class[word], state) + self.emission[word]

    def logprob(self, word: str, history: tuple[str, ...] = ()) -> float:
        """log p(class(word) | class history) + log p(word | class(word))."""
        return self.logprob_state(word, self.state(history))

    def class_logprob(self, cls_name: str, history: tuple[str, ...] = ()) -> float:
        """log p(class | class history) of the underlying class n-gram."""
        return self.base.logprob(cls_name, tuple(self.word_to_class.get(w, w) for w in history))


def lm_from_config(settings, sentences, vocab=None, word_to_class: Mapping[str, str] | None = None):
    """The LM of Sec. 3.3.4 from a ``RescamConfig.recognition`` section: a class n-gram when
    ``word_to_class`` is given (CLM methods of Table 9), else a word n-gram."""
    if word_to_class is not None:
        return ClassNGramLM.fit(sentences, word_to_class, order=settings.lm_order, smoothing=settings.smoothing,
                                vocab=vocab, emission_alpha=settings.emission_alpha, discount=settings.discount)
    return fit_lm(sentences, order=settings.lm_order, smoothing=settings.smoothing, vocab=vocab,
                  discount=settings.discount)
