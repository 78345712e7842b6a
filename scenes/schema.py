"""Pydantic v2 models of the versioned scene file ``"format": "rescam-scenes/1"``.

One scene is one teaching event of paper section 3.1: J_n candidate reference objects, the
trainer's relative location in each candidate's frame (eq. 1-2), and the utterance. The format
is described for users in docs/scene-format.md. All models are strict (no type coercion except
int -> float) and reject unknown keys.
"""

from __future__ import annotations

import math
import re
import types
import typing
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, ValidationInfo
from pydantic import field_validator, model_validator
from pydantic_core import PydanticCustomError

from .errors import SceneFormatError, format_loc
from .geometry import relative_location

__all__ = [
    "FORMAT", "Candidate", "Geometry", "Utterance", "Truth", "Scene", "SceneSet",
    "validate_scene_set", "split_transcript",
]

FORMAT = "rescam-scenes/1"
_WORD = re.compile(r"[A-Za-z]+")
_CFG = ConfigDict(strict=True, extra="forbid")


def _err(msg: str, **ctx: Any) -> PydanticCustomError:
    """A one-line error; ``field=`` (if given) is appended to the location when formatted."""
    return PydanticCustomError("rescam", "{detail}", {"detail": msg, **ctx})


def _finite(v: float) -> float:
    if not math.isfinite(v):
        raise _err(f"must be a finite number, got {v!r}")
    return v


Finite = Annotated[float, AfterValidator(_finite)]
Point = Annotated[list[Finite], Field(min_length=2, max_length=2)]


def _check_word(word: str) -> str:
    if not _WORD.fullmatch(word):
        raise _err(f"must be one word of romaji letters (A-Z, a-z), got {word!r}")
    return word


Word = Annotated[str, AfterValidator(_check_word)]


def split_transcript(text: str) -> list[str]:
    """Words of a transcript (space separated romaji, e.g. ``"kokowa migi dane"``; Table 7)."""
    return text.split()


class Candidate(BaseModel):
    """Trainer's location in candidate j's frame (eq. 1): ``distance`` l_nj [m], ``angle`` theta_nj [rad]."""

    model_config = _CFG
    distance: float
    angle: Finite
    category: int | None = None

    @field_validator("distance")
    @classmethod
    def _distance(cls, v: float) -> float:
        if not (math.isfinite(v) and v >= 0):
            raise _err(f"must be a finite number >= 0, got {v!r}")
        return v

    @field_validator("category")
    @classmethod
    def _category(cls, v: int | None) -> int | None:
        if v is not None and v < 0:
            raise _err(f"must be an integer >= 0, got {v!r}")
        return v


class Geometry(BaseModel):
    """World coordinates [m] of robot, trainer and the J_n objects; converted with eq. (1)."""

    model_config = _CFG
    robot: Point
    trainer: Point
    objects: list[Point]
    categories: list[int] | None = None

    @field_validator("objects")
    @classmethod
    def _objects(cls, v: list, info: ValidationInfo) -> list:
        if not v:
            raise _err("must list at least one object (J=0)")
        robot = info.data.get("robot")
        for j, obj in enumerate(v):
            if robot is not None and math.hypot(obj[0] - robot[0], obj[1] - robot[1]) < 1e-9:
                raise _err(f"object {j} coincides with the robot {robot}; its frame (eq. 1) is undefined")
        return v

    @field_validator("categories")
    @classmethod
    def _categories(cls, v: list[int] | None, info: ValidationInfo) -> list[int] | None:
        if v is None:
            return v
        objects = info.data.get("objects")
        if objects is not None and len(v) != len(objects):
            raise _err(f"ragged geometry: {len(v)} categories for {len(objects)} objects")
        for k, c in enumerate(v):
            if c < 0:
                raise _err(f"categories[{k}] must be an integer >= 0, got {c!r}")
        return v

    def to_candidates(self) -> list[Candidate]:
        """Candidates (l_nj, theta_nj) by eq. (1); see ``geometry.relative_location``."""
        dist, ang = relative_location(self.robot, self.trainer, self.objects)
        cats = self.categories or [None] * len(self.objects)
        return [Candidate(distance=float(d), angle=float(a), category=c) for d, a, c in zip(dist, ang, cats)]


class Utterance(BaseModel):
    """Spoken utterance y_n (eq. 14): a ``transcript`` (TRUEWORDS, Table 9) and/or a ``lattice`` path."""

    model_config = _CFG
    transcript: str | None = None
    lattice: str | None = None

    @field_validator("transcript")
    @classmethod
    def _transcript(cls, v: str | None) -> str | None:
        if v is None:
            return v
        words = split_transcript(v)
        if not words:
            raise _err(f"must contain at least one word, got {v!r}")
        for k, w in enumerate(words):
            if not _WORD.fullmatch(w):
                raise _err(f"word {k} must be romaji letters (A-Z, a-z), got {w!r}")
        return v

    @field_validator("lattice")
    @classmethod
    def _lattice(cls, v: str | None) -> str | None:
        if v is not None and not v.strip():
            raise _err(f"must be a non-empty file path, got {v!r}")
        return v

    @model_validator(mode="after")
    def _one(self) -> "Utterance":
        if self.transcript is None and self.lattice is None:
            raise _err("required: an utterance needs a 'transcript' (or a 'lattice' path)", field="transcript")
        return self

    @property
    def words(self) -> list[str] | None:
        return None if self.transcript is None else split_transcript(self.transcript)


class Truth(BaseModel):
    """Ground truth for evaluation: concept C_n (any int), reference pi_n in [0, J_n), words."""

    model_config = _CFG
    concept: int | None = None
    reference: int | None = None
    location_word: Word | None = None
    object_word: Word | None = None


class Scene(BaseModel):
    """One teaching scene n (section 3.1): exactly one of ``candidates`` / ``geometry``."""

    model_config = _CFG
    id: str | None = None
    candidates: list[Candidate] | None = None
    geometry: Geometry | None = None
    utterance: Utterance
    truth: Truth | None = None

    @field_validator("candidates")
    @classmethod
    def _candidates(cls, v: list | None) -> list | None:
        if v is not None and not v:
            raise _err("must list at least one candidate (J=0)")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> "Scene":
        if (self.candidates is None) == (self.geometry is None):
            got = "both" if self.candidates is not None else "neither"
            raise _err(f"exactly one of 'candidates' or 'geometry' is required, got {got}", field="candidates")
        ref = None if self.truth is None else self.truth.reference
        if ref is not None and not 0 <= ref < self.n_candidates:
            raise _err(f"must be in [0, {self.n_candidates}) (J={self.n_candidates}), got {ref}",
                       field="truth.reference")
        return self

    @property
    def n_candidates(self) -> int:
        """J_n (Table 2)."""
        return len(self.candidates) if self.candidates is not None else len(self.geometry.objects)

    def relative_candidates(self) -> list[Candidate]:
        """Candidates in their eq. (1) frames, converting ``geometry`` if needed."""
        return self.candidates if self.candidates is not None else self.geometry.to_candidates()


class SceneSet(BaseModel):
    """A whole scene file: ``format``, free ``meta`` dict, and N >= 1 ``scenes``."""

    model_config = _CFG
    format: str
    meta: dict[str, Any] = Field(default_factory=dict)
    scenes: list[Scene]

    @field_validator("format")
    @classmethod
    def _format(cls, v: str) -> str:
        if v != FORMAT:
            raise _err(f"must be {FORMAT!r}, got {v!r}")
        return v

    @field_validator("scenes")
    @classmethod
    def _scenes(cls, v: list[Scene]) -> list[Scene]:
        if not v:
            raise _err("must contain at least one scene (N=0)")
        seen: dict[str, int] = {}
        for i, s in enumerate(v):
            if s.id is not None and s.id in seen:
                raise _err(f"duplicate id {s.id!r} (also scenes[{seen[s.id]}])", field=f"{i}.id")
            if s.id is not None:
                seen[s.id] = i
        return v

    def scene_ids(self) -> tuple[str, ...]:
        """Stable ids: the scene's ``id`` or ``"scenes[i]"``."""
        return tuple(s.id if s.id is not None else f"scenes[{i}]" for i, s in enumerate(self.scenes))

    def to_arrays(self, vocab: typing.Sequence[str] | None = None):
        """SceneArrays of docs/contracts.md (TRUEWORDS words from transcripts); see ``io.scene_set_to_arrays``."""
        from .io import scene_set_to_arrays

        return scene_set_to_arrays(self, vocab=vocab)


# ---------------------------------------------------------------- error conversion

def _inner_model(annotation: Any) -> type[BaseModel] | None:
    """The BaseModel inside ``X``, ``list[X]`` or ``X | None`` (for listing allowed keys)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    origin = typing.get_origin(annotation)
    if origin in (list, typing.Union, types.UnionType):
        for arg in typing.get_args(annotation):
            found = _inner_model(arg)
            if found is not None:
                return found
    return None


def _model_at(loc: tuple) -> type[BaseModel] | None:
    model: type[BaseModel] | None = SceneSet
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part) if model else None
        model = _inner_model(field.annotation) if field else None
    return model


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _message(err: dict) -> str:
    loc, kind, ctx = tuple(err["loc"]), err["type"], err.get("ctx") or {}
    if kind == "rescam":
        sub = tuple(int(p) if p.isdigit() else p for p in ctx.get("field", "").split(".") if p)
        where = format_loc(loc + sub)
        return f"{where}: {ctx['detail']}"
    if kind == "missing":
        return f"{format_loc(loc)}: required field is missing"
    if kind == "extra_forbidden":
        model = _model_at(loc[:-1])
        allowed = f" (allowed: {', '.join(model.model_fields)})" if model else ""
        return f"{format_loc(loc)}: unknown key{allowed}"
    msg = err["msg"][0].lower() + err["msg"][1:]
    return f"{format_loc(loc)}: {msg}, got {_short(err.get('input'))}"


def validate_scene_set(data: Any) -> SceneSet:
    """Validate a decoded JSON document; every failure becomes ONE-line ``SceneFormatError``."""
    if not isinstance(data, dict):
        raise SceneFormatError(f"<root>: must be a JSON object with 'format' and 'scenes', got {type(data).__name__}")
    if "format" in data and data["format"] != FORMAT:
        raise SceneFormatError(f"format: must be {FORMAT!r}, got {_short(data['format'])}")
    try:
        return SceneSet.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        k = len(errors) - 1
        more = f" (and {k} more error{'s' if k > 1 else ''})" if k else ""
        raise SceneFormatError(_message(errors[0]) + more) from None
