"""OpenFst / AT&T text format reading and writing.

An FST text file has arc lines ``src dst ilabel olabel [weight]`` (acceptors: ``src dst label
[weight]``) and final-state lines ``state [weight]``; the source of the first line is the start
state.  Weights are costs in the tropical / log semiring, i.e. negative natural logs, so an arc's
``ac = -weight``.  Labels are symbols, or integers mapped through a symbol table
(:func:`read_symbols`, the ``fstcompile --isymbols`` format ``symbol id``).  ``<eps>`` and ``0``
are epsilon (:data:`~rescam.lexicon.lattice.EPS`).  Several final states, or a final state with
a weight, get EPS arcs carrying the final weight to a new super-final state.

OpenFst has one weight per arc, so what round-trips is the *total* score ``ac + lm`` (read back
as ``ac``, with ``lm = 0``); node times are not stored, nor trailing states without arcs.  Use
SLF (:mod:`rescam.lexicon.slf`) for a lossless copy.  Malformed input raises
:class:`~rescam.lexicon.lattice.LatticeError` with a one-line ``FILE:LINE: ...`` message.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from pathlib import Path


from .lattice import EPS, Lattice, LatticeError
from .slf import MAX_ITEMS, _Errors, read_source

_INT = re.compile(r"\d+")
_EPS_LABELS = (EPS, "0")


def read_symbols(path_or_text, *, name: str | None = None) -> dict[int, str]:
    """An OpenFst symbol table (lines ``symbol id``) as ``{id: symbol}``."""
    text, source = read_source(path_or_text, name)
    err = _Errors(source)
    table: dict[int, str] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        parts = raw.split()
        if not parts:
            continue
        if len(parts) != 2 or not _INT.fullmatch(parts[1]):
            raise err(lineno, f"expected 'symbol id', got {raw.strip()!r}")
        i = int(parts[1])
        if i in table:
            raise err(lineno, f"id {i} given twice ({table[i]!r} and {parts[0]!r})")
        table[i] = parts[0]
    return table


def _state(token: str, line: int, err: _Errors) -> int:
    if not _INT.fullmatch(token):
        raise err(line, f"state {token!r} is not a non-negative integer")
    v = int(token)
    if v >= MAX_ITEMS:
        raise err(line, f"state {v} is out of range [0, {MAX_ITEMS})")
    return v


def _weight(token: str, line: int, err: _Errors) -> float:
    try:
        w = float(token)
    except ValueError:
        raise err(line, f"weight {token!r} is not a number") from None
    if not math.isfinite(w):
        raise err(line, f"weight {token!r} is not finite (an infinite cost is an impossible arc; "
                        "leave the arc out)")
    return w


def _label(token: str, symbols: Mapping[int, str] | None, line: int, err: _Errors) -> str:
    if symbols is not None and _INT.fullmatch(token):
        i = int(token)
        if i == 0:                       # OpenFst reserves 0 for epsilon
            return EPS
        if i not in symbols:
            raise err(line, f"label {i} is not in the symbol table")
        token = symbols[i]
    return EPS if token in _EPS_LABELS else token


def read_fst_text(path_or_text, *, name: str | None = None,
                  symbols: Mapping[int, str] | str | os.PathLike | None = None,
                  acceptor: bool | None = None, label_side: str = "output") -> Lattice:
    """Read an OpenFst text FST from a path or text (a ``str`` containing a newline).

    ``symbols``: a ``{id: symbol}`` table or the path of a symbol file, used for integer labels.
    ``acceptor``: whether arc lines have one label (None: three-field arc lines mean yes).
    ``label_side``: the label a transducer arc keeps, ``"output"`` (words in ASR lattices) or
    ``"input"``.
    """
    if label_side not in ("input", "output"):
        raise ValueError(f"label_side must be 'input' or 'output', got {label_side!r}")
    if symbols is not None and not isinstance(symbols, Mapping):
        symbols = read_symbols(symbols)
    text, source = read_source(path_or_text, name)
    err = _Errors(source)
    rows = [(i, raw.split()) for i, raw in enumerate(text.splitlines(), start=1)]
    rows = [(i, parts) for i, parts in rows if parts and not parts[0].startswith("#")]
    if not rows:
        raise err(1, "no arcs and no final states")
    if acceptor is None:
        acceptor = any(len(p) == 3 for _, p in rows)
    arc_sizes = (3, 4) if acceptor else (4, 5)
    src, dst, labels, ac, lines = [], [], [], [], []
    finals: dict[int, tuple[float, int]] = {}
    for line, parts in rows:
        if len(parts) in (1, 2):
            s = _state(parts[0], line, err)
            if s in finals:
                raise err(line, f"state {s} is made final twice (first on line {finals[s][1]})")
            finals[s] = (_weight(parts[1], line, err) if len(parts) == 2 else 0.0, line)
        elif len(parts) in arc_sizes:
            lab = parts[2] if acceptor or label_side == "input" else parts[3]
            weight = _weight(parts[arc_sizes[0]], line, err) if len(parts) == arc_sizes[1] else 0.0
            src.append(_state(parts[0], line, err)); dst.append(_state(parts[1], line, err))
            labels.append(_label(lab, symbols, line, err)); ac.append(-weight); lines.append(line)
        else:
            kind = "an acceptor" if acceptor else "a transducer"
            raise err(line, f"{len(parts)} fields; {kind} line is 'src dst "
                            f"{'label' if acceptor else 'ilabel olabel'} [weight]' or 'state [weight]'")
    if not finals:
        raise err(rows[-1][0], "no final state (a line 'state [weight]')")
    start = _state(rows[0][1][0], rows[0][0], err)
    n = max([start, *src, *dst, *finals]) + 1
    end = _end(finals, n, src, dst, labels, ac)
    lattice_name = name or source
    try:
        return Lattice(n_nodes=max(n, end + 1), src=src, dst=dst, labels=labels, ac=ac,
                       start=start, end=end, name=lattice_name)
    except LatticeError as e:
        msg = str(e).removeprefix(f"{lattice_name}: ")
        raise err(lines[0] if lines else rows[0][0], msg) from None


def _end(finals: dict[int, tuple[float, int]], n: int, src, dst, labels, ac) -> int:
    """The end node: the one final state of weight 0, else a super-final reached by EPS arcs
    that carry each final weight (appended to the arc lists)."""
    if len(finals) == 1:
        (state, (weight, _)), = finals.items()
        if weight == 0.0:
            return state
    for state, (weight, _) in sorted(finals.items()):
        src.append(state); dst.append(n); labels.append(EPS); ac.append(-weight)
    return n


def _symbol(label: str, lattice: Lattice) -> str:
    if label == EPS:
        return EPS
    if not label or any(c.isspace() for c in label) or label == "0":
        raise LatticeError(f"{lattice.name}: label {label!r} cannot be written in OpenFst text "
                           "(empty, has whitespace, or reads back as epsilon)")
    return label


def write_fst_text(lattice: Lattice, path: str | os.PathLike | None = None) -> str:
    """The lattice as an OpenFst text acceptor-like transducer (``src dst label label cost``).

    The cost is ``-(ac + lm)``; the start state's arcs come first (OpenFst takes the first
    line's source as the start) and the end state is the only final state, with weight 0.
    """
    total = lattice.scores()
    order = sorted(range(lattice.n_arcs), key=lambda a: int(lattice.src[a]) != lattice.start)
    lines = []
    if not order or int(lattice.src[order[0]]) != lattice.start:
        # no arcs leave the start, so the only path is empty: start == end, written final first
        lines.append(f"{lattice.start}")
    for a in order:
        lab = _symbol(lattice.labels[a], lattice)
        lines.append(f"{int(lattice.src[a])}\t{int(lattice.dst[a])}\t{lab}\t{lab}\t{-float(total[a])!r}")
    if lattice.end != lattice.start or lines[0] != f"{lattice.start}":
        lines.append(f"{lattice.end}")
    text = "\n".join(lines) + "\n"
    if path is not None:
        Path(path).write_text(text, encoding="utf-8")
    return text


__all__ = ["read_fst_text", "write_fst_text", "read_symbols"]
