"""Phoneme inventory, romaji -> phoneme tokenisation and phoneme accuracy (PAR, paper Sec. 5.2).

Words in ``rescam`` are romaji strings in the Julius dictation-kit convention used by the paper
(Tables 4, 10, 12): ``N`` is the moraic nasal, ``q`` the geminate (sokuon), long vowels are written
doubled (``seNpuuki``) and therefore count as *two* vowel tokens.  Tokenisation is a greedy
longest match over an inventory, so multi-letter consonants (``sh``, ``ch``, ``ts``, ``ky`` ...)
are single tokens.  Matching is case-sensitive because ``N`` and ``n`` are different phonemes.
"""

from __future__ import annotations

from collections.abc import Iterable

from rapidfuzz.distance import Levenshtein

#: Julius-style Japanese phoneme inventory (data).  Vowels, the special morae ``N`` (moraic nasal)
#: and ``q`` (geminate), plain consonants, and palatalised / affricate multi-letter consonants.
#: Julius' long-vowel symbols (``a:``) are deliberately absent: long vowels are doubled letters.
JULIUS_PHONEMES: tuple[str, ...] = (
    # vowels
    "a", "i", "u", "e", "o",
    # special morae
    "N", "q",
    # plain consonants
    "k", "g", "s", "z", "t", "d", "n", "h", "b", "p", "m", "r", "w", "y", "f", "j", "v",
    # multi-letter consonants (affricates, palatalised)
    "sh", "ch", "ts", "ky", "gy", "ny", "hy", "my", "ry", "py", "by", "ty", "dy", "zy",
)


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
