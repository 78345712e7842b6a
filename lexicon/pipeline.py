"""Scenes -> lattices -> K candidate word-sequence lists (step (i) of Algorithm 1, Sec. 3.3.1).

The default acoustic front end is the simulated phoneme recognizer; a scene whose utterance
names a ``lattice`` file (HTK SLF ``.slf/.lat/.htk`` or OpenFst text ``.fst/.txt``, a path
relative to the scene file) is read instead.  Phoneme lattices are recognised with the current
language model (initially every syllable at uniform probability), the word lattices are turned
into syllable lattices by dividing each word arc's score over its syllables, and the segmenter
samples the K lists from those.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rescam.lexicon.channel import ChannelSettings
from rescam.lexicon.lattice import Lattice, LatticeError
from rescam.lexicon.ngram import UniformLM
from rescam.lexicon.phonemes import PhonemeSet, load_phoneme_set, romaji_to_phonemes, syllabify
from rescam.lexicon.recognition import (Lexicon, build_lexicon, recognition_kwargs, recognize_corpus,
                                        syllable_label, syllable_lexicon, word_to_syllable_lattice)
from rescam.lexicon.recognizer import SimulatedRecognizer
from rescam.lexicon.segmenter import Segmenter, SegmenterSettings, WordLists

SLF_SUFFIXES = (".slf", ".lat", ".htk")
FST_SUFFIXES = (".fst", ".txt")


def read_lattice(path: Path, name: str | None = None) -> Lattice:
    """A lattice file by its extension (SLF or OpenFst text)."""
    from rescam.lexicon.openfst import read_fst_text
    from rescam.lexicon.slf import read_slf

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{name or path}: lattice file {str(path)!r} not found")
    if path.suffix.lower() in SLF_SUFFIXES:
        return read_slf(path, drop=("<s>", "</s>", "<sil>", "sil", "SIL"))
    if path.suffix.lower() in FST_SUFFIXES:
        return read_fst_text(path)
    raise ValueError(f"{name or path}: lattice file {path.name!r}: unknown format "
                     f"(use {', '.join(SLF_SUFFIXES + FST_SUFFIXES)})")


def phoneme_lattices(scene_set, cfg, *, seed: int, base_dir: Path | None = None) -> list[Lattice]:
    """One phoneme lattice per scene: the named file if the scene has one, else simulated
    (each scene on its own random stream spawned from ``seed + recognizer.seed_offset``)."""
    rec = SimulatedRecognizer.from_config(cfg.recognizer)
    streams = np.random.SeedSequence(seed + cfg.recognizer.seed_offset).spawn(len(scene_set.scenes))
    base = Path(base_dir) if base_dir is not None else Path(".")
    out = []
    for sc, stream in zip(scene_set.scenes, streams):
        if sc.utterance.lattice is not None:
            out.append(read_lattice(base / sc.utterance.lattice, name=f"scene {sc.id!r}"))
            continue
        words = (sc.utterance.transcript or "").split()
        if not words:
            raise ValueError(f"scene {sc.id!r}: utterance.transcript: empty utterance")
        ph = tuple(p for w in words for p in romaji_to_phonemes(w))
        out.append(rec.lattice(ph, rng=np.random.default_rng(stream), name=sc.id))
    return out


def syllable_units() -> tuple[str, ...]:
    """The unit inventory of syllable lattices: every label ``word_to_syllable_lattice`` emits."""
    return tuple(syllable_lexicon().keys())


def syllable_lattices(lattices, cfg, *, lm=None, words=()) -> list[Lattice]:
    """Recognise phoneme lattices with ``lm`` (default: uniform over syllables) and split the
    word lattices into syllable lattices (Sec. 3.3.1)."""
    lexicon = Lexicon(build_lexicon(words))
    lm = lm or UniformLM(tuple(syllable_lexicon().keys()))
    kwargs = {**recognition_kwargs(cfg.recognition), "n_best": 0}     # the word lattices only
    recs = recognize_corpus(lattices, lexicon, lm, **kwargs)
    return [word_to_syllable_lattice(r.word_lattice, lexicon) for r in recs]


def text_units(transcripts, units: str, phoneme_set: PhonemeSet | None = None) -> list[tuple[str, ...]]:
    """1-best text with spaces removed, as phonemes or syllable labels.

    With a phoneme set whose tokens are written apart (``separator = " "``, e.g. CMU English)
    every whitespace-separated token of a transcript is one phoneme."""
    pset = phoneme_set or load_phoneme_set("japanese")
    out = []
    for t in transcripts:
        if pset.separator:
            ph = pset.tokenize(pset.separator.join(t.split()))
        else:
            ph = tuple(p for w in t.split() for p in pset.tokenize(w))
        if units == "phoneme":
            out.append(ph)
        else:
            out.append(tuple(syllable_label(s) for s in syllabify(ph, vowels=pset.vowels)))
    return out


def settings_from_config(cfg) -> SegmenterSettings:
    s = cfg.segmentation
    return SegmenterSettings(
        max_units=s.max_units, max_paths=s.max_paths, acoustic_scale=s.acoustic_scale, lm_scale=s.lm_scale, sweeps=s.sweeps,
        warm_sweeps=s.warm_sweeps, anneal_sweeps=s.anneal_sweeps, anneal_start=s.anneal_start,
        resample_hyper=s.resample_hyper, resample_length=s.resample_length, discount_prior=(s.discount_a, s.discount_b),
        strength_prior=(s.strength_shape, s.strength_rate), length_mean=s.length_mean,
        bigram_strength_prior=None if s.bigram_strength_shape is None else (s.bigram_strength_shape, s.bigram_strength_rate),
        length_prior=(s.length_shape, s.length_rate), eos_base=s.eos_base, type_moves=s.type_moves,
        block_moves=s.block_moves,
        channel=channel_from_config(cfg))


def channel_from_config(cfg) -> ChannelSettings:
    """The substitution channel's settings (``segmentation.channel_*``), for the segmenter and
    for Algorithm 1's final recognition (``iterative.final_channel``)."""
    s = cfg.segmentation
    return ChannelSettings(eps=s.channel_eps, variants=s.channel_variants,
                           min_utterances=s.channel_min_utterances, min_units=s.channel_min_units,
                           deletion_share=s.channel_deletion_share, two_edit_units=s.channel_two_edit_units,
                           insertions=s.channel_insertions)


def make_segmenter(cfg, *, units: str, lists: int, seed: int) -> Segmenter:
    """A segmenter over syllables (Sec. 3.3.1) or over the phonemes of ``segmentation.phoneme_set``."""
    if units == "syllable":
        lex = syllable_lexicon()      # the channel (segmentation.channel_eps) compares syllables by phonemes
        return Segmenter(tuple(lex), settings_from_config(cfg), n_chains=lists, seed=seed,
                         unit_phonemes=tuple(lex.values()))
    pset = load_phoneme_set(cfg.segmentation.phoneme_set)
    # words are written with the set's separator, but a list file separates words by spaces
    sep = pset.separator if not pset.separator.isspace() else "_"
    return Segmenter(pset.phonemes, settings_from_config(cfg), n_chains=lists, seed=seed, separator=sep)


def segment_scenes(scene_set, cfg, *, lists: int | None = None, seed: int = 0, text: bool = False,
                   base_dir: Path | None = None, progress: bool = False) -> tuple[WordLists, Segmenter]:
    """K lists for a scene set: from simulated / named lattices, or from 1-best text."""
    lists = lists or cfg.segmentation.lists
    names = [sc.id for sc in scene_set.scenes]
    if text:
        seg = make_segmenter(cfg, units=cfg.segmentation.units, lists=lists, seed=seed)
        for sc in scene_set.scenes:
            if sc.utterance.transcript is None:     # the format already rejects empty transcripts
                raise ValueError(f"scene {sc.id!r}: utterance.transcript: --text needs a transcript, "
                                 "this scene only names a lattice")
        seg.set_text(text_units([sc.utterance.transcript for sc in scene_set.scenes], cfg.segmentation.units,
                                load_phoneme_set(cfg.segmentation.phoneme_set)), names)
    else:
        phon = phoneme_lattices(scene_set, cfg, seed=seed, base_dir=base_dir)
        if cfg.segmentation.units == "syllable":
            lats = syllable_lattices(phon, cfg)
        else:
            lats = [lat.remove_epsilons() for lat in phon]
        seg = make_segmenter(cfg, units=cfg.segmentation.units, lists=lists, seed=seed)
        seg.set_corpus(lats)
    seg.run(progress=progress)
    return seg.lists(), seg


__all__ = ["phoneme_lattices", "syllable_lattices", "syllable_units", "text_units", "segment_scenes",
           "make_segmenter", "settings_from_config", "channel_from_config", "read_lattice", "LatticeError"]
