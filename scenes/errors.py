"""Errors raised while reading or checking scene data.

Every message is a single line that names the scene and the field, e.g.
``scenes[12].candidates[1].distance: must be a finite number >= 0, got nan``.
"""

from __future__ import annotations

__all__ = ["SceneFormatError", "format_loc"]


class SceneFormatError(ValueError):
    """Scene data does not follow the ``rescam-scenes/1`` format (docs/scene-format.md)."""

    def __init__(self, message: str) -> None:
        # Guarantee the one-line promise even if a caller passes a multi-line text.
        super().__init__(" ".join(str(message).splitlines()).strip())


def format_loc(loc: tuple) -> str:
    """Render a pydantic-style location tuple as ``scenes[3].candidates[1].distance``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<root>"
