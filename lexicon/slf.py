"""HTK Standard Lattice Format (SLF) reading and writing.

SLF (HTK book, chapter "HTK Standard Lattice Format") is a text format: header fields
(``VERSION=``, ``UTTERANCE=``, ``base=``, ``lmscale=`` ...), a size line ``N=<nodes> L=<links>``,
node lines ``I=<id> t=<time> W=<word>`` and link lines ``J=<id> S=<from> E=<to> W=<word> a=<ac>
l=<lm>``.  Conventions this reader follows (docs/lattices.md):

* Scores are logs in base ``base=`` (default e; ``base=0`` means plain probabilities) and are
  converted to natural logs.  ``lmscale`` / ``wdpenalty`` / ``acscale`` are *not* applied (HTK
  stores unscaled scores); they are returned in :class:`SlfHeader`.
* A word may sit on the link or on a node.  HTK's forward convention puts on a node the word
  *ending* there, so a link takes the word of its end node.  PocketSphinx writes the word that
  *starts* at a node (its ``a=`` is that word's score), so a link takes the word of its start
  node; ``node_words=None`` picks this for files that say they come from PocketSphinx.
* ``!NULL`` becomes :data:`~rescam.lexicon.lattice.EPS`; ``<s>`` / ``</s>`` stay labels unless
  named in ``drop`` (e.g. ``drop=SENTENCE_MARKERS``).
* Without ``start=`` / ``end=``, the start is the node with no incoming links and the end the node
  with no outgoing links; several of either get EPS links from a new super-start / to a new
  super-final node.

Every malformed input raises :class:`~rescam.lexicon.lattice.LatticeError` with a one-line
message ``FILE:LINE: ...``.  :func:`write_slf` is lossless: ``read_slf(write_slf(lat))`` gives
back the labels, scores (``repr`` floats), times, start, end and node count.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .lattice import EPS, Lattice, LatticeError

#: SLF's null word; read as (and written for) :data:`EPS`.
NULL_WORD = "!NULL"
#: Sentence / silence markers of HTK, Sphinx and Julius; pass as ``drop`` to read them as EPS.
SENTENCE_MARKERS: tuple[str, ...] = ("<s>", "</s>", "<sil>", "!SENT_START", "!SENT_END")
#: Upper bound on node / link counts and ids, so a garbled number cannot allocate gigabytes.
MAX_ITEMS = 10_000_000

# key=value; a value is "double quoted", 'single quoted' (backslash escapes) or bare.
_FIELD = re.compile(r"""([^\s=]+)=(?:"((?:[^"\\]|\\.)*)"|'((?:[^'\\]|\\.)*)'|(\S*))(?=\s|$)""")
_ESCAPE = re.compile(r"\\(.)")
_INT = re.compile(r"[+-]?\d+")
# HTK's long field names and their one-letter abbreviations.
_ALIASES = {"NODES": "N", "LINKS": "L", "time": "t", "WORD": "W", "var": "v", "div": "d",
            "acoustic": "a", "START": "S", "END": "E", "ngram": "n", "language": "l"}
_HEADER_FLOATS = ("lmscale", "wdpenalty", "acscale", "base", "tscale", "lmpen")


@dataclass(frozen=True)
class SlfHeader:
    """The header of an SLF file (values as written; scales are not applied to the lattice)."""

    version: str | None = None
    utterance: str | None = None
    base: float = math.e
    lmscale: float | None = None
    wdpenalty: float | None = None
    acscale: float | None = None
    start: int | None = None
    end: int | None = None
    n_nodes: int | None = None
    n_links: int | None = None
    node_words: str = "end"
    fields: dict[str, str] = field(default_factory=dict)


@dataclass
class _Node:
    line: int
    time: float = math.nan
    word: str | None = None
    ac: float | None = None


@dataclass
class _Link:
    line: int
    id: int
    src: int
    dst: int
    word: str | None
    ac: float | None
    lm: float | None


# ---------------------------------------------------------------------------- input text
def read_source(path_or_text, name: str | None) -> tuple[str, str]:
    """(text, display name) of a path or of text (a ``str`` with a newline is text).

    Shared with :mod:`rescam.lexicon.openfst`.  Undecodable bytes raise ``LatticeError`` with
    the line, so binary garbage reads like any other malformed file.
    """
    if isinstance(path_or_text, (os.PathLike, bytes)) or (isinstance(path_or_text, str)
                                                          and "\n" not in path_or_text):
        path = Path(os.fsdecode(path_or_text))
        label = name or str(path)
        data = path.read_bytes()
    elif isinstance(path_or_text, str):
        return path_or_text, name or "<string>"
    else:
        raise TypeError(f"expected a path or text, got {type(path_or_text).__name__}")
    try:
        return data.decode("utf-8"), label
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        raise LatticeError(f"{label}:{line}: not UTF-8 text ({err.reason})") from None


class _Errors:
    """Builds ``FILE:LINE: message`` errors for one file."""

    def __init__(self, source: str):
        self.source = source

    def __call__(self, line: int, message: str) -> LatticeError:
        return LatticeError(f"{self.source}:{line}: {' '.join(message.split())}")


# ---------------------------------------------------------------------------- tokenising
def _fields(text: str, line: int, err: _Errors) -> dict[str, str]:
    """The key=value fields of one line, abbreviations resolved (``WORD`` -> ``W``)."""
    out: dict[str, str] = {}
    pos, n = 0, len(text)
    while pos < n:
        if text[pos].isspace():
            pos += 1
            continue
        m = _FIELD.match(text, pos)
        if m is None:
            bad = text[pos:].split(maxsplit=1)[0]
            raise err(line, f"bad field {bad!r}: expected key=value")
        key = _ALIASES.get(m.group(1), m.group(1))
        if m.group(2) is not None or m.group(3) is not None:
            value = _ESCAPE.sub(r"\1", m.group(2) if m.group(2) is not None else m.group(3))
        else:
            value = m.group(4)
        if key in out:
            raise err(line, f"field {key!r} given twice")
        out[key] = value
        pos = m.end()
    return out


def _int(fields: dict[str, str], key: str, line: int, err: _Errors) -> int:
    value = fields[key]
    if not _INT.fullmatch(value):
        raise err(line, f"field {key}={value!r} is not an integer")
    v = int(value)
    if not 0 <= v < MAX_ITEMS:
        raise err(line, f"field {key}={v} is out of range [0, {MAX_ITEMS})")
    return v


def _float(fields: dict[str, str], key: str, line: int, err: _Errors) -> float:
    value = fields[key]
    try:
        v = float(value)
    except ValueError:
        raise err(line, f"field {key}={value!r} is not a number") from None
    if not math.isfinite(v):
        raise err(line, f"field {key}={value!r} is not a finite number")
    return v


# ---------------------------------------------------------------------------- reading
def read_slf(path_or_text, *, name: str | None = None, drop: Iterable[str] = (),
             node_words: str | None = None) -> Lattice:
    """Read an HTK SLF lattice from a path or from text (a ``str`` containing a newline).

    ``name`` replaces the path in error messages (and names the lattice when the file has no
    ``UTTERANCE=``).  Labels in ``drop`` become EPS.  ``node_words`` says which node's word a
    link takes when the link has none: ``"end"`` (HTK forward lattices), ``"start"``
    (PocketSphinx, HTK backward lattices) or ``None``: the ``dir=`` header if given, else
    ``"start"`` for files written by PocketSphinx, else ``"end"``.
    """
    return read_slf_with_header(path_or_text, name=name, drop=drop, node_words=node_words)[0]


def read_slf_with_header(path_or_text, *, name: str | None = None, drop: Iterable[str] = (),
                         node_words: str | None = None) -> tuple[Lattice, SlfHeader]:
    """:func:`read_slf` that also returns the file's :class:`SlfHeader`."""
    if node_words not in (None, "start", "end"):
        raise ValueError(f"node_words must be 'start', 'end' or None, got {node_words!r}")
    text, source = read_source(path_or_text, name)
    err = _Errors(source)
    header, hlines, nodes, links = _parse(text, err)
    node_words = node_words or _node_words(header, text)
    lat = _build(header, hlines, nodes, links, set(drop), node_words, err, name or source)
    return lat, _header(header, hlines, node_words, err)


def _parse(text: str, err: _Errors):
    """Split the file into header fields, node and link records (syntax checks only)."""
    header: dict[str, str] = {}
    hlines: dict[str, int] = {}
    nodes: dict[int, _Node] = {}
    links: list[_Link] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line == ".":
            raise err(lineno, "sub-lattices ('.' terminator, SUBLAT=) are not supported")
        f = _fields(line, lineno, err)
        first = next(iter(f))
        if first == "I":
            _node(f, lineno, nodes, err)
        elif first == "J":
            links.append(_link(f, lineno, err))
        else:
            if nodes or links:
                raise err(lineno, f"header field {first!r} after the node / link definitions")
            if "SUBLAT" in f:
                raise err(lineno, "sub-lattices (SUBLAT=) are not supported")
            for key, value in f.items():
                if key in header:
                    raise err(lineno, f"header field {key!r} given twice")
                header[key], hlines[key] = value, lineno
    return header, hlines, nodes, links


def _node(f: dict[str, str], line: int, nodes: dict[int, _Node], err: _Errors) -> None:
    i = _int(f, "I", line, err)
    if i in nodes:
        raise err(line, f"node I={i} defined twice (first on line {nodes[i].line})")
    node = _Node(line)
    if "t" in f:
        node.time = _float(f, "t", line, err)
    node.word = f.get("W")
    if "a" in f:
        node.ac = _float(f, "a", line, err)
    nodes[i] = node


def _link(f: dict[str, str], line: int, err: _Errors) -> _Link:
    for key in ("S", "E"):
        if key not in f:
            raise err(line, f"link J={f['J']} has no {key}= field")
    scores = {k: _float(f, k, line, err) for k in ("a", "l", "n") if k in f}
    lm = scores.get("l", scores.get("n"))      # 'l' is the total LM score; 'n' the n-gram part
    return _Link(line, _int(f, "J", line, err), _int(f, "S", line, err), _int(f, "E", line, err),
                 f.get("W"), scores.get("a"), lm)


def _node_words(header: dict[str, str], text: str) -> str:
    direction = header.get("dir", "").lower()
    if direction in ("b", "backward"):
        return "start"
    if direction in ("f", "forward"):
        return "end"
    # PocketSphinx labels a node with the word that starts there (and says so in a comment).
    head = text[:200]
    return "start" if "generated by PocketSphinx" in head else "end"


def _header(header: dict[str, str], hlines: dict[str, int], node_words: str, err: _Errors) -> SlfHeader:
    floats = {k: _float(header, k, hlines[k], err) for k in _HEADER_FLOATS if k in header}
    ints = {k: _int(header, k, hlines[k], err) for k in ("start", "end", "N", "L") if k in header}
    return SlfHeader(version=header.get("VERSION", header.get("V")),
                     utterance=header.get("UTTERANCE", header.get("U")),
                     base=floats.get("base", math.e), lmscale=floats.get("lmscale"),
                     wdpenalty=floats.get("wdpenalty"), acscale=floats.get("acscale"),
                     start=ints.get("start"), end=ints.get("end"), n_nodes=ints.get("N"),
                     n_links=ints.get("L"), node_words=node_words, fields=dict(header))


def _score_converter(header: dict[str, str], hlines: dict[str, int], err: _Errors):
    """A function mapping a file score to a natural log (``base=``; 0 means probabilities)."""
    if "base" not in header:
        return lambda v, line: v
    base = _float(header, "base", hlines["base"], err)
    if base == 0.0:
        def from_prob(v: float, line: int) -> float:
            if v <= 0.0:
                raise err(line, f"score {v!r} is not a positive probability (base=0 means "
                                "scores are probabilities, not logs)")
            return math.log(v)
        return from_prob
    if base < 0.0 or base == 1.0:
        raise err(hlines["base"], f"base={base!r} is not a valid log base (use > 0, != 1, or 0)")
    factor = math.log(base)
    return lambda v, line: v * factor


def _counts(header, hlines, nodes, links, err: _Errors) -> tuple[int, int]:
    """The node count, and the line to blame for lattice-level problems."""
    size_line = hlines.get("N", hlines.get("L", 1))
    if "L" in header and _int(header, "L", hlines["L"], err) != len(links):
        raise err(hlines["L"], f"L={header['L']} but the file defines {len(links)} links")
    if "N" in header:
        n = _int(header, "N", hlines["N"], err)
        if nodes and len(nodes) != n:
            raise err(hlines["N"], f"N={n} but the file defines {len(nodes)} nodes")
    elif nodes:
        n = max(nodes) + 1
    else:
        n = max((max(k.src, k.dst) for k in links), default=0) + 1
    for i, node in nodes.items():
        if i >= n:
            raise err(node.line, f"node I={i} is not below N={n}")
    seen: dict[int, int] = {}
    for k in links:
        if k.id in seen:
            raise err(k.line, f"link J={k.id} defined twice (first on line {seen[k.id]})")
        seen[k.id] = k.line
        for fld, v in (("S", k.src), ("E", k.dst)):
            if v >= n or (nodes and v not in nodes):
                raise err(k.line, f"link J={k.id} field {fld}={v} refers to an undefined node")
    return n, size_line


def _build(header, hlines, nodes, links, drop, node_words, err: _Errors, source: str) -> Lattice:
    n, size_line = _counts(header, hlines, nodes, links, err)
    convert = _score_converter(header, hlines, err)
    links = sorted(links, key=lambda k: k.id)
    src = [k.src for k in links]
    dst = [k.dst for k in links]
    labels, ac, lm = [], [], []
    for k in links:
        word_node = nodes.get(k.dst if node_words == "end" else k.src)
        word = k.word if k.word is not None else (word_node.word if word_node else None)
        a = k.ac if k.ac is not None else (word_node.ac if k.word is None and word_node else None)
        labels.append(EPS if word in (None, NULL_WORD) or word in drop else word)
        ac.append(0.0 if a is None else convert(a, k.line))
        lm.append(0.0 if k.lm is None else convert(k.lm, k.line))
    times = np.array([nodes[i].time if i in nodes else math.nan for i in range(n)])
    has_times = bool(np.isfinite(times).any())
    start = _int(header, "start", hlines["start"], err) if "start" in header else None
    end = _int(header, "end", hlines["end"], err) if "end" in header else None
    for fld, v in (("start", start), ("end", end)):
        if v is not None and v >= n:
            raise err(hlines[fld], f"{fld}={v} is not a node (N={n})")
    arcs = _Arcs(n, src, dst, labels, ac, lm, list(times))
    if start is None:
        start = arcs.unique_or_super(incoming=False, line=size_line, err=err)
    if end is None:
        end = arcs.unique_or_super(incoming=True, line=size_line, err=err)
    name = header.get("UTTERANCE", header.get("U")) or source
    try:
        return Lattice(n_nodes=arcs.n, src=arcs.src, dst=arcs.dst, labels=arcs.labels, ac=arcs.ac,
                       lm=arcs.lm, start=start, end=end, name=name,
                       times=np.asarray(arcs.times) if has_times else None)
    except LatticeError as e:
        msg = str(e).removeprefix(f"{name}: ")
        raise err(_cycle_line(links, n) or size_line, msg) from None


@dataclass
class _Arcs:
    """Arc lists under construction (super-start / super-final nodes are appended here)."""

    n: int
    src: list[int]
    dst: list[int]
    labels: list[str]
    ac: list[float]
    lm: list[float]
    times: list[float]

    def unique_or_super(self, *, incoming: bool, line: int, err: _Errors) -> int:
        """The one node without incoming (start) / outgoing (end) links, or a new node joined to
        all of them by EPS links.  Isolated nodes are neither."""
        has_in, has_out = set(self.dst), set(self.src)
        if self.n == 1 and not self.src:
            return 0
        if incoming:
            cands = sorted(has_in - has_out)
        else:
            cands = sorted(has_out - has_in)
        if not cands:
            what = "end (no node lacks outgoing links)" if incoming else "start (no node lacks incoming links)"
            raise err(line, f"cannot find the {what}; the links form a cycle or there are none; "
                            "give start= / end= in the header")
        if len(cands) == 1:
            return cands[0]
        new = self.n
        self.n += 1
        for v in cands:
            self.src.append(v if incoming else new)
            self.dst.append(new if incoming else v)
            self.labels.append(EPS); self.ac.append(0.0); self.lm.append(0.0)
        ts = [self.times[v] for v in cands if math.isfinite(self.times[v])]
        self.times.append((max(ts) if incoming else min(ts)) if ts else math.nan)
        return new


def _cycle_line(links: list[_Link], n: int) -> int | None:
    """The line of a link on a cycle, if the links have one (for the error message)."""
    out: dict[int, list[int]] = {}
    indeg = [0] * n
    for k in links:
        out.setdefault(k.src, []).append(k.dst)
        indeg[k.dst] += 1
    stack = [v for v in range(n) if indeg[v] == 0]
    while stack:
        for w in out.get(stack.pop(), ()):
            indeg[w] -= 1
            if indeg[w] == 0:
                stack.append(w)
    # nodes still with in-degree lie on or after a cycle; a link between two such nodes whose
    # end can reach its start closes one -- the first remaining link is a fine pointer.
    rest = {v for v in range(n) if indeg[v] > 0}
    lines = [k.line for k in links if k.src in rest and k.dst in rest]
    return min(lines) if lines else None


# ---------------------------------------------------------------------------- writing
def _quote(value: str) -> str:
    """A field value as SLF text: bare when it reads back as itself, else double-quoted."""
    if value and not any(c.isspace() for c in value) and value[0] not in "\"'":
        return value
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_slf(lattice: Lattice, path: str | os.PathLike | None = None) -> str:
    """The lattice as SLF text (words on links, natural-log scores); also written to ``path``.

    Lossless: times (when present), labels, ``ac`` / ``lm`` (``repr`` floats), start, end and
    the node count read back unchanged.  EPS is written as ``!NULL``; a label that *is*
    ``!NULL`` could not be told apart, so it raises ``LatticeError``.
    """
    if NULL_WORD in lattice.labels:
        raise LatticeError(f"{lattice.name}: label {NULL_WORD!r} cannot be written to SLF "
                           "(it reads back as epsilon)")
    lines = ["# HTK Standard Lattice Format, written by rescam (words on links, natural logs)",
             "VERSION=1.0", f"UTTERANCE={_quote(lattice.name)}",
             f"start={lattice.start}", f"end={lattice.end}",
             f"N={lattice.n_nodes}\tL={lattice.n_arcs}"]
    for i in range(lattice.n_nodes):
        t = None if lattice.times is None else float(lattice.times[i])
        lines.append(f"I={i}" if t is None or not math.isfinite(t) else f"I={i}\tt={t!r}")
    for a in range(lattice.n_arcs):
        word = NULL_WORD if lattice.labels[a] == EPS else _quote(lattice.labels[a])
        lines.append(f"J={a}\tS={int(lattice.src[a])}\tE={int(lattice.dst[a])}\tW={word}"
                     f"\ta={float(lattice.ac[a])!r}\tl={float(lattice.lm[a])!r}")
    text = "\n".join(lines) + "\n"
    if path is not None:
        Path(path).write_text(text, encoding="utf-8")
    return text
