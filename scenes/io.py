"""Read / write ``rescam-scenes/1`` JSON files and convert them to ``SceneArrays`` (docs/scene-format.md)."""

from __future__ import annotations

import json
import os
from typing import Any, Sequence

import numpy as np

from .arrays import SceneArrays, angle_to_float32, dense_labels, encode_words
from .errors import SceneFormatError
from .schema import FORMAT, SceneSet, validate_scene_set

__all__ = ["load_scenes", "loads_scenes", "save_scenes", "dumps_scenes", "scene_set_to_arrays",
           "scene_set_from_arrays", "SceneSet"]


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise SceneFormatError(f"duplicate key {key!r} in a JSON object")
        out[key] = value
    return out


def loads_scenes(text: str, source: str = "<string>") -> SceneSet:
    """Parse and validate JSON text; ``source`` names the input in syntax errors."""
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as exc:
        raise SceneFormatError(f"{source}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    except SceneFormatError as exc:
        raise SceneFormatError(f"{source}: {exc}") from None
    return validate_scene_set(data)


def load_scenes(path: str | os.PathLike) -> SceneSet:
    """Load and validate a scene file; every problem is a one-line ``SceneFormatError``."""
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    return loads_scenes(text, source=os.fspath(path))


def dumps_scenes(scene_set: SceneSet) -> str:
    """Canonical JSON text (2-space indent, keys in schema order, absent fields omitted)."""
    data = scene_set.model_dump(mode="json", exclude_none=True)
    data["meta"] = scene_set.meta      # keep explicit nulls inside the free meta dict
    return json.dumps(data, indent=2, ensure_ascii=False, allow_nan=False) + "\n"


def save_scenes(scene_set: SceneSet, path: str | os.PathLike) -> None:
    """Write ``scene_set`` as JSON; ``load_scenes(path)`` gives an equal ``SceneSet``."""
    text = dumps_scenes(scene_set)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)


# ------------------------------------------------------------------ SceneSet -> arrays

def _word_lists(scene_set: SceneSet) -> list[list[str]]:
    lists = []
    for i, scene in enumerate(scene_set.scenes):
        words = scene.utterance.words
        if words is None:
            raise SceneFormatError(
                f"scenes[{i}].utterance.transcript: required to build word arrays (TRUEWORDS); "
                f"this scene only has lattice {scene.utterance.lattice!r}")
        lists.append(words)
    return lists


def scene_set_to_arrays(scene_set: SceneSet, vocab: Sequence[str] | None = None) -> SceneArrays:
    """Padded arrays of docs/contracts.md; ``geometry`` scenes are converted with eq. (1).

    Vocabulary = sorted set of transcript words unless ``vocab`` is given (TRUEWORDS, Table 9).
    """
    scenes = scene_set.scenes
    cands = [s.relative_candidates() for s in scenes]
    n, j = len(scenes), max(len(c) for c in cands)
    dist = np.zeros((n, j)); ang = np.zeros((n, j)); cat = np.full((n, j), -1, np.int32)
    mask = np.zeros((n, j), bool)
    for i, cs in enumerate(cands):
        for k, c in enumerate(cs):
            dist[i, k], ang[i, k], mask[i, k] = c.distance, c.angle, True
            cat[i, k] = -1 if c.category is None else c.category
    lists = _word_lists(scene_set)
    if vocab is not None:
        known = set(vocab)
        for i, ws in enumerate(lists):
            missing = [w for w in ws if w not in known]
            if missing:
                raise SceneFormatError(f"scenes[{i}].utterance.transcript: word {missing[0]!r} is not in the given vocab")
    words, wmask, vocab_t = encode_words(lists, vocab)
    truths = [s.truth for s in scenes]
    get = lambda name: [None if t is None else getattr(t, name) for t in truths]  # noqa: E731
    has_obj = any(w is not None for w in get("object_word"))
    return SceneArrays(
        distance=dist.astype(np.float32), angle=np.where(mask, angle_to_float32(ang), np.float32(0)),
        cand_mask=mask, category=cat, words=words, word_mask=wmask, vocab=vocab_t,
        true_concept=dense_labels(get("concept")),
        true_reference=np.array([-1 if r is None else r for r in get("reference")], dtype=np.int32),
        true_location_word=tuple(get("location_word")), scene_ids=scene_set.scene_ids(),
        true_object_word=tuple(get("object_word")) if has_obj else None,
    ).validate()


# ------------------------------------------------------------------ arrays -> SceneSet

def _scene_dict(a: SceneArrays, n: int) -> dict:
    cands = []
    for k in np.flatnonzero(a.cand_mask[n]):
        c = {"distance": float(a.distance[n, k]), "angle": float(a.angle[n, k])}
        if a.category[n, k] >= 0:
            c["category"] = int(a.category[n, k])
        cands.append(c)
    transcript = " ".join(a.vocab[w] for w in a.words[n][a.word_mask[n]])
    truth = {"concept": int(a.true_concept[n]) if a.true_concept[n] >= 0 else None,
             "reference": int(a.true_reference[n]) if a.true_reference[n] >= 0 else None,
             "location_word": a.true_location_word[n],
             "object_word": a.true_object_word[n] if a.true_object_word is not None else None}
    truth = {k: v for k, v in truth.items() if v is not None}
    scene: dict = {"id": a.scene_ids[n], "candidates": cands, "utterance": {"transcript": transcript}}
    if truth:
        scene["truth"] = truth
    return scene


def scene_set_from_arrays(arrays: SceneArrays, meta: dict | None = None) -> SceneSet:
    """The inverse of ``to_arrays`` (candidates form, transcripts from ``words``), for writing files."""
    arrays.validate()
    data = {"format": FORMAT, "meta": dict(meta or {}),
            "scenes": [_scene_dict(arrays, n) for n in range(arrays.n_scenes)]}
    return validate_scene_set(data)
