"""Phoneme inventory, romaji -> phoneme tokenisation and phoneme accuracy (PAR, paper Sec. 5.2).

Words in ``rescam`` are romaji strings in the Julius dictation-kit convention used by the paper
(Tables 4, 10, 12): ``N`` is the moraic nasal, ``q`` the geminate (sokuon), long vowels are written
doubled (``seNpuuki``) and therefore count as *two* vowel tokens.  Tokenisation is a greedy
longest match over an inventory, so multi-letter consonants (``sh``, ``ch``, ``ts``, ``ky`` ...)
are single tokens.  Matching is case-sensitive because ``N`` and ``n`` are different phonemes.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from rapidfuzz.distance import Levenshtein

_DATA = "data"               # package folder of the phoneme-set TOML files
#: Phoneme sets shipped in ``lexicon/data`` (other TOML files there hold other data).
BUILTIN_PHONEME_SETS: tuple[str, ...] = ("japanese", "english_cmu")
_SET_KEYS = {"name", "description", "separator", "phonemes", "vowels", "special_morae", "silence"}


@dataclass(frozen=True)
class PhonemeSet:
    """A phoneme inventory loaded from data (``lexicon/data/*.toml``).

    ``separator`` is what joins tokens in a written word: ``""`` for romaji (tokenised by greedy
    longest match), ``" "`` for CMU-style phone strings.  ``vowels``, ``special_morae`` and
    ``silence`` are subsets of ``phonemes``; ``silence`` marks tokens that stand for no sound
    of a word (``SIL``) and behave like an epsilon.
    """

    name: str
    phonemes: tuple[str, ...]
    vowels: tuple[str, ...]
    special_morae: tuple[str, ...]
    separator: str
    silence: tuple[str, ...] = ()
    description: str = ""

    def tokenize(self, word: str) -> tuple[str, ...]:
        """Split a written word into tokens of this set (ValueError on an unknown token)."""
        if not self.separator:
            return romaji_to_phonemes(word, self.phonemes)
        tokens = tuple(t for t in word.split(self.separator) if t)
        unknown = [t for t in tokens if t not in self.phonemes]
        if unknown:
            raise ValueError(f"word {word!r}: {unknown[0]!r} is not a phoneme of {self.name!r}")
        return tokens

    def join(self, tokens: Iterable[str]) -> str:
        """Write tokens as a word (the inverse of :meth:`tokenize`)."""
        tokens = tuple(tokens)
        if not self.separator:
            return phonemes_to_romaji(tokens, self.phonemes)
        return self.separator.join(tokens)


def load_phoneme_set(name_or_path: str | Path) -> PhonemeSet:
    """Load a phoneme set: ``"japanese"``, ``"english_cmu"`` or a path to a TOML file.

    The file needs ``name``, ``phonemes``, ``vowels``, ``special_morae`` and ``separator``
    (optional: ``silence``, ``description``).  An invalid file raises ``ValueError`` naming the
    file and the field.
    """
    key = str(name_or_path)
    if isinstance(name_or_path, str) and "/" not in key and not key.endswith(".toml"):
        if key not in BUILTIN_PHONEME_SETS:
            raise ValueError(f"unknown phoneme set {key!r}; built in: {', '.join(BUILTIN_PHONEME_SETS)}, "
                             "or give the path of a TOML file")
        res = resources.files(__package__ or "rescam.lexicon").joinpath(_DATA, f"{key}.toml")
        return _parse_phoneme_set(res.read_text(encoding="utf-8"), f"{key}.toml")
    path = Path(name_or_path)
    return _parse_phoneme_set(path.read_text(encoding="utf-8"), str(path))


def _parse_phoneme_set(text: str, source: str) -> PhonemeSet:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{source}: not valid TOML: {err}") from None
    unknown = sorted(set(data) - _SET_KEYS)
    if unknown:
        raise ValueError(f"{source}: unknown field '{unknown[0]}' (allowed: {', '.join(sorted(_SET_KEYS))})")
    for fld in ("name", "phonemes", "vowels", "special_morae", "separator"):
        if fld not in data:
            raise ValueError(f"{source}: missing field '{fld}'")
    for fld in ("name", "separator", "description"):
        if fld in data and not isinstance(data[fld], str):
            raise ValueError(f"{source}: field '{fld}' must be a string")
    lists = {fld: _token_list(data.get(fld, []), source, fld)
             for fld in ("phonemes", "vowels", "special_morae", "silence")}
    if not lists["phonemes"]:
        raise ValueError(f"{source}: field 'phonemes' is empty")
    if data["separator"] and any(data["separator"] in t for t in lists["phonemes"]):
        raise ValueError(f"{source}: field 'phonemes' has a token containing the separator "
                         f"{data['separator']!r}")
    inventory = set(lists["phonemes"])
    for fld in ("vowels", "special_morae", "silence"):
        missing = [t for t in lists[fld] if t not in inventory]
        if missing:
            raise ValueError(f"{source}: field '{fld}' has {missing[0]!r}, which is not in 'phonemes'")
    return PhonemeSet(name=data["name"], separator=data["separator"],
                      description=data.get("description", ""), **lists)


def _token_list(value, source: str, fld: str) -> tuple[str, ...]:
    """A list of distinct non-empty strings, or ValueError naming the field."""
    if not isinstance(value, list) or not all(isinstance(t, str) for t in value):
        raise ValueError(f"{source}: field '{fld}' must be a list of strings")
    if any(not t or t != t.strip() for t in value):
        raise ValueError(f"{source}: field '{fld}' has an empty or space-padded token")
    seen: set[str] = set()
    for t in value:
        if t in seen:
            raise ValueError(f"{source}: field '{fld}' lists {t!r} twice")
        seen.add(t)
    return tuple(value)


#: The Julius-style Japanese phoneme set (``lexicon/data/japanese.toml``).
JAPANESE: PhonemeSet = load_phoneme_set("japanese")

#: Julius-style Japanese phoneme inventory (data: ``lexicon/data/japanese.toml``).  Vowels, the
#: special morae ``N`` (moraic nasal) and ``q`` (geminate), plain consonants, and palatalised /
#: affricate multi-letter consonants.  Julius' long-vowel symbols (``a:``) are deliberately
#: absent: long vowels are doubled letters.
JULIUS_PHONEMES: tuple[str, ...] = JAPANESE.phonemes


def romaji_to_phonemes(word: str, inventory: Iterable[str] = JULIUS_PHONEMES) -> tuple[str, ...]:
    """Split ``word`` into phoneme tokens by greedy longest match over ``inventory``.

    ``romaji_to_phonemes("seNpuuki") == ("s", "e", "N", "p", "u", "u", "k", "i")``.
    Raises ``ValueError`` naming the word and position when no inventory entry matches.
    """
    tokens_by_len = sorted({t for t in inventory if t}, key=len, reverse=True)
    if not tokens_by_len:
        raise ValueError("phoneme inventory is empty")
    lengths = sorted({len(t) for t in tokens_by_len}, reverse=True)
    table = set(tokens_by_len)
    out: list[str] = []
    i = 0
    while i < len(word):
        for n in lengths:
            piece = word[i:i + n]
            if len(piece) == n and piece in table:
                out.append(piece)
                i += n
                break
        else:
            raise ValueError(
                f"word {word!r}: no phoneme of the inventory matches at position {i} ({word[i]!r})"
            )
    return tuple(out)


def phoneme_accuracy(estimated: str, correct: str,
                     inventory: Iterable[str] = JULIUS_PHONEMES) -> float:
    """Phoneme accuracy rate of one word (paper Sec. 5.2, Table 12).

    ``max(0, 1 - Levenshtein(est_tokens, correct_tokens) / len(correct_tokens))`` with the
    edit distance taken over phoneme tokens, e.g. PAR(seNpuki, seNpuuki) = 1 - 1/8 = 0.875.
    """
    inventory = tuple(inventory)
    ref = romaji_to_phonemes(correct, inventory)
    if not ref:
        raise ValueError("correct word is empty; phoneme accuracy is undefined")
    est = romaji_to_phonemes(estimated, inventory)
    dist = Levenshtein.distance(list(est), list(ref))
    return max(0.0, 1.0 - dist / len(ref))



def phonemes_to_romaji(tokens: Iterable[str], inventory: Iterable[str] = JULIUS_PHONEMES, *,
                       strict: bool = True) -> str:
    """Write phoneme tokens as a romaji word: the inverse of :func:`romaji_to_phonemes`.

    ``phonemes_to_romaji(romaji_to_phonemes(w)) == w`` for every word.  With ``strict`` the
    tokens must be in ``inventory`` and must read back as themselves: ``("s", "h", "i")``
    joins to ``"shi"``, which tokenises as ``("sh", "i")``, so it raises ``ValueError``.
    """
    tokens = tuple(tokens)
    word = "".join(tokens)
    if strict:
        inventory = tuple(inventory)
        table = set(inventory)
        for i, t in enumerate(tokens):
            if t not in table:
                raise ValueError(f"token {i} ({t!r}) is not in the phoneme inventory")
        back = romaji_to_phonemes(word, inventory)
        if back != tokens:
            raise ValueError(f"tokens {tokens} join to {word!r}, which reads back as {back}; "
                             "the romaji spelling is ambiguous (pass strict=False to join anyway)")
    return word


def phoneme_edit_distance(a: Sequence[str], b: Sequence[str]) -> int:
    """Levenshtein distance between two phoneme *token* sequences (rapidfuzz).

    ``phoneme_edit_distance(("s","e","N"), ("s","e")) == 1``.  Pass token sequences, not
    romaji strings (a string would be compared letter by letter, where ``"sh"`` is two edits):
    a ``str`` raises ``TypeError``; tokenise it with :func:`romaji_to_phonemes` first.
    """
    for name, seq in (("a", a), ("b", b)):
        if isinstance(seq, str):
            raise TypeError(f"phoneme_edit_distance: argument {name} is a str ({seq!r}); "
                            "pass a sequence of phoneme tokens, e.g. romaji_to_phonemes(word)")
    return int(Levenshtein.distance(list(a), list(b)))


#: Vowels of the Julius inventory; a mora is (consonant) vowel, or ``N`` or ``q`` alone.
JULIUS_VOWELS: tuple[str, ...] = JAPANESE.vowels
#: Phonemes that are a mora on their own (moraic nasal, geminate).
JULIUS_SPECIAL_MORAE: tuple[str, ...] = JAPANESE.special_morae


def syllabify(phonemes, vowels=JULIUS_VOWELS) -> tuple[tuple[str, ...], ...]:
    """Group phoneme tokens into syllables (morae): consonants attach to the next vowel.

    ``syllabify(("s","e","N","p","u","u","k","i")) == (("s","e"), ("N",), ("p","u"), ("u",), ("k","i"))``.
    A long vowel is two morae (its second vowel stands alone); consonants with no following
    vowel (recognition errors) form a syllable of their own, so every phoneme sequence has a
    syllabification and joining the syllables gives the phonemes back.
    """
    vowels = set(vowels)
    out: list[tuple[str, ...]] = []
    pending: list[str] = []
    for p in phonemes:
        if p in vowels:
            out.append(tuple(pending) + (p,))
            pending = []
        elif p in JULIUS_SPECIAL_MORAE:
            if pending:
                out.append(tuple(pending)); pending = []
            out.append((p,))
        else:
            if pending:               # two consonants in a row: the first stands alone
                out.append(tuple(pending))
            pending = [p]
    if pending:
        out.append(tuple(pending))
    return tuple(out)


def syllable_inventory(inventory=JULIUS_PHONEMES, vowels=JULIUS_VOWELS) -> tuple[tuple[str, ...], ...]:
    """Every syllable over ``inventory``: each vowel, each consonant + vowel, ``N`` and ``q``.

    The initial language model of Sec. 3.3.1 holds exactly these at uniform probability.
    """
    vowels = tuple(v for v in vowels)
    cons = [p for p in inventory if p not in vowels and p not in JULIUS_SPECIAL_MORAE]
    sylls = [(v,) for v in vowels] + [(c, v) for c in cons for v in vowels]
    sylls += [(p,) for p in JULIUS_SPECIAL_MORAE if p in inventory]
    return tuple(sylls)
