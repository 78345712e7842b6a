"""``SceneArrays``: the padded NumPy arrays that enter every sampler (docs/contracts.md).

Scene n has J_n candidates (Table 2) and T_n words; arrays pad to J = max J_n and T = max T_n,
with ``cand_mask`` / ``word_mask`` marking real entries. ``distance``/``angle`` are (l_nj, theta_nj)
of eq. (1)-(2); angles are wrapped to [0, 2 pi).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .errors import SceneFormatError
from .geometry import TWO_PI, wrap_angle
from .schema import split_transcript

__all__ = ["SceneArrays", "from_arrays", "encode_words", "angle_to_float32"]


def angle_to_float32(angle) -> np.ndarray:
    """Wrap to [0, 2 pi) and cast to float32 without rounding up to 2 pi."""
    a = wrap_angle(angle).astype(np.float32)
    return np.where(a.astype(np.float64) >= TWO_PI, np.float32(0.0), a)


@dataclass(frozen=True)
class SceneArrays:
    """Arrays of N scenes, J candidates, T word slots, V vocabulary words (docs/contracts.md)."""

    distance: np.ndarray          # [N, J] float32, l_nj in metres, padded 0
    angle: np.ndarray             # [N, J] float32, theta_nj in [0, 2 pi), padded 0
    cand_mask: np.ndarray         # [N, J] bool
    category: np.ndarray          # [N, J] int32, -1 when absent
    words: np.ndarray             # [N, T] int32 ids into vocab, padded 0
    word_mask: np.ndarray         # [N, T] bool, >= 1 True per row
    vocab: tuple[str, ...]
    true_concept: np.ndarray      # [N] int32, dense 0..S_true-1, -1 when absent
    true_reference: np.ndarray    # [N] int32, -1 when absent
    true_location_word: tuple[str | None, ...]
    scene_ids: tuple[str, ...]
    true_object_word: tuple[str | None, ...] | None = None   # Experiment II (section 6.1); optional

    @property
    def n_scenes(self) -> int:
        """N."""
        return int(self.distance.shape[0])

    @property
    def n_candidates(self) -> int:
        """J = max_n J_n."""
        return int(self.distance.shape[1])

    @property
    def vocab_size(self) -> int:
        """V = len(vocab)."""
        return len(self.vocab)

    @property
    def x(self) -> np.ndarray:
        """Observed site ``x`` of the model: [N, J, 2] = (distance, angle) (eq. 2)."""
        return np.stack([self.distance, self.angle], axis=-1)

    def validate(self) -> "SceneArrays":
        """Check shapes, dtypes, NaN and ranges; raise a one-line ``SceneFormatError`` naming the field."""
        _check_candidate_block(self)
        _check_word_block(self)
        _check_truth(self)
        return self

    def with_words(self, words, word_mask, vocab: Sequence[str]) -> "SceneArrays":
        """A validated copy with another word list (e.g. a segmentation of section 3.3.1)."""
        return dataclasses.replace(
            self, words=np.asarray(words, dtype=np.int32), word_mask=np.asarray(word_mask, dtype=bool),
            vocab=tuple(vocab)).validate()


# ------------------------------------------------------------------ validation helpers

def _need(arr: Any, name: str, shape: tuple, dtype) -> None:
    if not isinstance(arr, np.ndarray):
        raise SceneFormatError(f"{name}: must be a numpy array, got {type(arr).__name__}")
    if arr.dtype != dtype:
        raise SceneFormatError(f"{name}: dtype must be {np.dtype(dtype).name}, got {arr.dtype.name}")
    if arr.shape != shape:
        raise SceneFormatError(f"{name}: shape must be {list(shape)}, got {list(arr.shape)}")


def _first(bad: np.ndarray) -> str:
    return str(list(int(i) for i in np.argwhere(bad)[0]))


def _check_candidate_block(a: SceneArrays) -> None:
    if not isinstance(a.distance, np.ndarray) or a.distance.ndim != 2:
        raise SceneFormatError(f"distance: must be a 2-d [N, J] array, got {np.shape(a.distance)}")
    nj = a.distance.shape
    _need(a.distance, "distance", nj, np.float32)
    _need(a.angle, "angle", nj, np.float32)
    _need(a.cand_mask, "cand_mask", nj, np.bool_)
    _need(a.category, "category", nj, np.int32)
    for name, arr in (("distance", a.distance), ("angle", a.angle)):
        if np.isnan(arr).any():
            raise SceneFormatError(f"{name}: contains NaN at {_first(np.isnan(arr))}")
        if np.isinf(arr).any():
            raise SceneFormatError(f"{name}: contains inf at {_first(np.isinf(arr))}")
    checks = (
        ("distance", a.distance < 0, "negative value"),
        ("angle", (a.angle < 0) | (a.angle.astype(np.float64) >= TWO_PI), "value outside [0, 2 pi)"),
        ("category", a.category < -1, "value < -1"),
        ("distance", ~a.cand_mask & (a.distance != 0), "non-zero padding"),
    )
    for name, bad, what in checks:
        if bad.any():
            raise SceneFormatError(f"{name}: {what} at {_first(bad)}")
    empty = ~a.cand_mask.any(axis=1)
    if empty.any():
        raise SceneFormatError(f"cand_mask: scene {int(np.argmax(empty))} has no candidate (J=0)")


def _check_word_block(a: SceneArrays) -> None:
    n = a.distance.shape[0]
    if not isinstance(a.words, np.ndarray) or a.words.ndim != 2:
        raise SceneFormatError(f"words: must be a 2-d [N, T] array, got {np.shape(a.words)}")
    _need(a.words, "words", (n, a.words.shape[1]), np.int32)
    _need(a.word_mask, "word_mask", a.words.shape, np.bool_)
    if not isinstance(a.vocab, tuple) or not all(isinstance(w, str) for w in a.vocab):
        raise SceneFormatError("vocab: must be a tuple of str")
    if len(set(a.vocab)) != len(a.vocab):
        raise SceneFormatError("vocab: contains duplicate words")
    bad = a.word_mask & ((a.words < 0) | (a.words >= len(a.vocab)))
    if bad.any():
        raise SceneFormatError(f"words: id outside [0, {len(a.vocab)}) at {_first(bad)}")
    if (~a.word_mask & (a.words != 0)).any():
        raise SceneFormatError(f"words: non-zero padding at {_first(~a.word_mask & (a.words != 0))}")
    empty = ~a.word_mask.any(axis=1)
    if empty.any():
        raise SceneFormatError(f"word_mask: scene {int(np.argmax(empty))} has no word")


def _check_truth(a: SceneArrays) -> None:
    n = a.distance.shape[0]
    _need(a.true_concept, "true_concept", (n,), np.int32)
    _need(a.true_reference, "true_reference", (n,), np.int32)
    if (a.true_concept < -1).any():
        raise SceneFormatError(f"true_concept: value < -1 at {_first(a.true_concept < -1)}")
    j_n = a.cand_mask.sum(axis=1)
    bad = (a.true_reference < -1) | (a.true_reference >= j_n)
    if bad.any():
        raise SceneFormatError(f"true_reference: outside [-1, J_n) at {_first(bad)}")
    for name in ("true_location_word", "scene_ids") + (("true_object_word",) if a.true_object_word is not None else ()):
        value = getattr(a, name)
        if not isinstance(value, tuple) or len(value) != n:
            raise SceneFormatError(f"{name}: must be a tuple of length N={n}")


# ------------------------------------------------------------------ construction

def _rectangular(rows, name: str, dtype) -> np.ndarray:
    if isinstance(rows, np.ndarray):
        arr = rows
    else:
        rows = list(rows)
        lengths = {len(r) for r in rows}
        if len(lengths) > 1:
            raise SceneFormatError(f"{name}: ragged rows (lengths {sorted(lengths)}); pad them and pass cand_mask")
        arr = np.asarray(rows)
    if arr.ndim != 2:
        raise SceneFormatError(f"{name}: must be 2-d [N, J], got shape {list(arr.shape)}")
    if not np.issubdtype(arr.dtype, np.number) and arr.dtype != np.bool_:
        raise SceneFormatError(f"{name}: must be numeric, got dtype {arr.dtype}")
    return arr.astype(dtype)


def encode_words(word_lists: Sequence[Sequence[str]], vocab: Sequence[str] | None = None,
                 names: Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Pad word lists to [N, T] ids + mask; vocab = sorted set of words unless given."""
    vocab = tuple(sorted({w for ws in word_lists for w in ws})) if vocab is None else tuple(vocab)
    index = {w: k for k, w in enumerate(vocab)}
    t = max((len(ws) for ws in word_lists), default=0)
    words = np.zeros((len(word_lists), t), dtype=np.int32)
    mask = np.zeros((len(word_lists), t), dtype=bool)
    for n, ws in enumerate(word_lists):
        where = names[n] if names is not None else f"words[{n}]"
        if not ws:
            raise SceneFormatError(f"{where}: scene has no word")
        for i, w in enumerate(ws):
            if w not in index:
                raise SceneFormatError(f"{where}: word {w!r} is not in the given vocab")
            words[n, i], mask[n, i] = index[w], True
    return words, mask, vocab


def dense_labels(labels: Sequence[int | None]) -> np.ndarray:
    """Re-index concept labels densely 0..S-1 by sorted original value; None -> -1."""
    order = {v: k for k, v in enumerate(sorted({v for v in labels if v is not None}))}
    return np.array([-1 if v is None else order[v] for v in labels], dtype=np.int32)


def from_arrays(distance, angle, words, *, cand_mask=None, category=None, vocab=None,
                true_concept=None, true_reference=None, true_location_word=None,
                scene_ids=None, true_object_word=None) -> SceneArrays:
    """Build validated ``SceneArrays`` from Python lists / arrays.

    ``distance``/``angle``: rectangular [N, J] (pad rows and pass ``cand_mask`` for J_n < J);
    ``words``: per scene a transcript string or a list of word strings (vocab built sorted unless
    given). Angles in radians, any value (wrapped). Truth entries None or -1 mean absent;
    concept labels are re-indexed densely 0..S-1.
    """
    dist = _rectangular(distance, "distance", np.float64)
    ang = _rectangular(angle, "angle", np.float64)
    if ang.shape != dist.shape:
        raise SceneFormatError(f"angle: shape {list(ang.shape)} != distance shape {list(dist.shape)}")
    if np.isnan(dist).any():
        raise SceneFormatError(f"distance: contains NaN at {_first(np.isnan(dist))}")
    if np.isnan(ang).any() or np.isinf(ang).any():
        raise SceneFormatError(f"angle: contains NaN/inf at {_first(~np.isfinite(ang))}")
    n = dist.shape[0]
    mask = np.ones(dist.shape, bool) if cand_mask is None else _rectangular(cand_mask, "cand_mask", bool)
    cat = np.full(dist.shape, -1, np.int32) if category is None else _rectangular(category, "category", np.int32)
    if len(words) != n:
        raise SceneFormatError(f"words: {len(words)} scenes for distance with N={n}")
    lists = [split_transcript(w) if isinstance(w, str) else list(w) for w in words]
    w_ids, w_mask, vocab = encode_words(lists, vocab)
    absent = lambda v: v is None or v < 0  # noqa: E731  (-1 = absent, as in the contract)
    ref = [None] * n if true_reference is None else [None if absent(r) else int(r) for r in true_reference]
    con = [None] * n if true_concept is None else [None if absent(c) else int(c) for c in true_concept]
    return SceneArrays(
        distance=np.where(mask, dist, 0.0).astype(np.float32),
        angle=np.where(mask, angle_to_float32(ang), np.float32(0)).astype(np.float32),
        cand_mask=mask, category=np.where(mask, cat, -1).astype(np.int32),
        words=w_ids, word_mask=w_mask, vocab=vocab,
        true_concept=dense_labels(con),
        true_reference=np.array([-1 if r is None else r for r in ref], dtype=np.int32),
        true_location_word=tuple([None] * n if true_location_word is None else true_location_word),
        scene_ids=tuple(f"scenes[{i}]" for i in range(n)) if scene_ids is None else tuple(scene_ids),
        true_object_word=None if true_object_word is None else tuple(true_object_word),
    ).validate()
