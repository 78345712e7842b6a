"""Recognition with a lexicon and an LM (rescam.lexicon.recognition), Sec. 3.3.1."""

import time

import numpy as np
import pytest

from rescam.config import load_config
from rescam.lexicon.lattice import EPS, Lattice
from rescam.lexicon.ngram import EOS, ClassNGramLM, KneserNeyLM, UniformLM, sentence_logprob
from rescam.lexicon.phonemes import romaji_to_phonemes
from rescam.lexicon.recognition import (Lexicon, build_lexicon, recognition_kwargs, recognize, recognize_corpus,
                                        syllable_lattice_to_phoneme_lattice, syllable_lexicon,
                                        word_to_syllable_lattice)
from rescam.lexicon.recognizer import SimulatedRecognizer, corpus_phonemes
from rescam.scenes import simulate_experiment1

WORDS = ("kokowa", "mae", "dane")


def _linear(text: str, seed: int = 0, name: str = "utt") -> Lattice:
    phones = romaji_to_phonemes(text)
    ac = -np.random.default_rng(seed).uniform(0.1, 1.0, len(phones))
    return Lattice.linear(phones, ac=ac, name=name)


def test_trained_lm_recognises_the_words():
    lex = build_lexicon(WORDS)
    lm = KneserNeyLM.fit(["kokowa mae dane"] * 5, vocab=lex)
    rec = recognize(_linear("kokowamaedane"), lex, lm)
    assert rec.best == WORDS
    assert rec.word_lattice.labels.count(EOS) >= 1
    assert len(rec.nbest) == 10 and len({w for w, _ in rec.nbest}) == 10      # distinct sequences
    scores = [s for _, s in rec.nbest]
    assert scores == sorted(scores, reverse=True)


def test_no_nbest_gives_the_same_word_lattice():
    """``n_best=0`` (Algorithm 1 before its last iteration) skips the N-best, nothing else."""
    lex = build_lexicon(WORDS)
    lm = KneserNeyLM.fit(["kokowa mae dane"] * 5, vocab=lex)
    full, bare = (recognize(_linear("kokowamaedane"), lex, lm, n_best=n) for n in (10, 0))
    assert bare.nbest == [] and full.nbest
    for f in ("src", "dst", "ac", "lm"):
        assert np.array_equal(getattr(bare.word_lattice, f), getattr(full.word_lattice, f))
    assert bare.word_lattice.labels == full.word_lattice.labels
    with pytest.raises(ValueError, match="n_best=0"):
        bare.best
    with pytest.raises(ValueError, match="n_best must be >= 0"):
        recognize(_linear("kokowamaedane"), lex, lm, n_best=-1)


def test_uniform_syllable_lm_gives_syllables():
    lex = build_lexicon(WORDS)
    rec = recognize(_linear("kokowamaedane"), lex, UniformLM(syllable_lexicon()))
    assert rec.best == ("ko", "ko", "wa", "ma", "e", "da", "ne")


def test_ranking_is_scaled_ac_plus_scaled_lm_plus_penalty():
    """On a linear lattice a word's acoustic score is the sum of its phonemes' scores."""
    lex = build_lexicon(WORDS)
    lm = KneserNeyLM.fit(["kokowa mae dane", "kokowa mae"], vocab=lex)
    lat = _linear("kokowamaedane", seed=4)
    kw = dict(acoustic_scale=0.5, lm_scale=2.0, word_insertion_penalty=-1.5)
    rec = recognize(lat, lex, lm, **kw)
    for words, score in rec.nbest[:5]:
        ac = float(lat.ac.sum())                     # every segmentation covers all phonemes once
        expect = 0.5 * ac + 2.0 * sentence_logprob(lm, words) - 1.5 * len(words)
        assert score == pytest.approx(expect, abs=1e-9)
    # lm holds exact LM log probabilities; the penalty lives in ac as penalty / acoustic_scale
    best = rec.word_lattice.nbest(1, acoustic_scale=0.5, lm_scale=2.0)[0]
    assert best[1] == pytest.approx(rec.nbest[0][1])


def _tiny():
    """Sausage m {a | e} e-or-eps {k | <eps>}: 8 phoneme paths, some spellable several ways."""
    arcs = [(0, 1, "m", -0.1), (1, 2, "a", -0.2), (1, 2, "e", -1.0), (2, 3, "e", -0.3), (2, 3, EPS, -1.5),
            (3, 4, "k", -0.7), (3, 4, "u", -0.4)]
    src, dst, lab, ac = zip(*arcs)
    lat = Lattice(n_nodes=5, src=src, dst=dst, labels=lab, ac=ac, name="tiny")
    lex = {"ma": ("m", "a"), "me": ("m", "e"), "mae": ("m", "a", "e"), "e": ("e",), "a": ("a",),
           "ku": ("k", "u"), "u": ("u",), "k": ("k",), "m": ("m",), "eu": ("e", "u")}
    return lat, lex


def _paths(lat: Lattice):
    out = lat.out_arcs()

    def walk(v):
        if v == lat.end:
            yield (), 0.0
        for a in out[v]:
            for rest, s in walk(int(lat.dst[a])):
                lab = () if lat.labels[a] == EPS else (lat.labels[a],)
                yield lab + rest, s + lat.ac[a]
    return list(walk(lat.start))


def _segmentations(phones, lex):
    if not phones:
        yield ()
        return
    for w, p in lex.items():
        if phones[:len(p)] == p:
            for rest in _segmentations(phones[len(p):], lex):
                yield (w,) + rest


@pytest.mark.parametrize("penalty", [0.0, -0.7])
def test_word_lattice_total_equals_brute_force(penalty):
    lat, lex = _tiny()
    sents = ["mae u", "ma e u", "me k"]
    lm = KneserNeyLM.fit(sents, order=2, vocab=lex)
    brute = []
    for phones, ac in _paths(lat):
        for words in _segmentations(phones, lex):
            brute.append(ac + sentence_logprob(lm, words) + penalty * len(words))
    rec = recognize(lat, lex, lm, word_insertion_penalty=penalty, n_best=3)
    assert rec.word_lattice.log_total() == pytest.approx(float(np.logaddexp.reduce(brute)), abs=1e-9)


def test_class_lm_composes_exactly():
    lat, lex = _tiny()
    lm = ClassNGramLM.fit(["mae u", "ma e u", "me k"], {"mae": "<LOC>", "me": "<LOC>"}, vocab=lex)
    brute = [ac + sentence_logprob(lm, words) for phones, ac in _paths(lat) for words in _segmentations(phones, lex)]
    rec = recognize(lat, lex, lm)
    assert rec.word_lattice.log_total() == pytest.approx(float(np.logaddexp.reduce(brute)), abs=1e-9)


def test_syllable_lattice_divides_scores_equally():
    lex = build_lexicon(WORDS)
    lm = KneserNeyLM.fit(["kokowa mae dane"] * 5, vocab=lex)
    wl = recognize(_linear("kokowamaedane"), lex, lm, word_insertion_penalty=-0.5).word_lattice
    raw = word_to_syllable_lattice(wl, lex, remove_epsilons=False)
    # the chain of word arc a starts at wl.src[a]; the arcs of the chains come in arc order
    pos = 0
    for a, word in enumerate(wl.labels):
        k = 1 if word == EOS else len(word_syllables := _sylls(lex[word]))
        chain = slice(pos, pos + k)
        assert raw.ac[chain].sum() == pytest.approx(wl.ac[a]) and raw.lm[chain].sum() == pytest.approx(wl.lm[a])
        assert np.allclose(raw.ac[chain], wl.ac[a] / k)
        if word != EOS:
            assert raw.labels[chain] == word_syllables
        pos += k
    syl = word_to_syllable_lattice(wl, lex)
    assert EPS not in syl.labels
    for scales in [(1.0, 1.0), (0.3, 2.0)]:
        assert syl.log_total(*scales) == pytest.approx(wl.log_total(*scales), abs=1e-9)
    assert syl.nbest(1)[0][0] == ("ko", "ko", "wa", "ma", "e", "da", "ne")
    assert syl.nbest(1)[0][1] == pytest.approx(wl.nbest(1)[0][1])
    ph = syllable_lattice_to_phoneme_lattice(syl)
    assert ph.nbest(1)[0][0] == romaji_to_phonemes("kokowamaedane")
    assert ph.log_total(0.3, 2.0) == pytest.approx(wl.log_total(0.3, 2.0), abs=1e-9)


def _sylls(phones):
    from rescam.lexicon.phonemes import syllabify
    return tuple("".join(s) for s in syllabify(phones))


def test_syllable_labels_round_trip_to_phonemes():
    for label, phones in syllable_lexicon().items():
        assert romaji_to_phonemes(label) == phones


def test_errors_name_lattice_and_label():
    lex = build_lexicon(WORDS)
    lm = UniformLM(lex)
    bad = Lattice.linear(("k", "o", "X"), name="s042")
    with pytest.raises(ValueError, match=r"s042: label 'X'"):
        recognize(bad, lex, lm)
    with pytest.raises(ValueError, match="lexicon is empty"):
        recognize(_linear("mae"), {}, lm)
    with pytest.raises(ValueError, match=r"s043: no sequence of lexicon words"):
        recognize(_linear("mae", name="s043"), {"ma": ("m", "a")}, UniformLM(["ma"]))
    with pytest.raises(ValueError, match=r"lexicon\['zz'\]: unknown phoneme"):
        recognize(_linear("mae"), {"zz": ("zz",)}, lm)
    with pytest.raises(ValueError, match=r"utt: word '\w+' of arc \d+ is not in the lexicon"):
        wl = recognize(_linear("mae"), lex, lm).word_lattice
        word_to_syllable_lattice(wl, {"ma": ("m", "a")})
    with pytest.raises(ValueError, match="not a romaji syllable"):
        syllable_lattice_to_phoneme_lattice(Lattice.linear(("ko", "x!"), name="sy"))


def test_corpus_speed_and_accuracy():
    """76 simulated Experiment I lattices (PER 0.2, density 1.5), ~240-entry lexicon, KN 3-gram
    on the true transcripts: a few seconds at most (measured ~0.15 s).  With PER 0 the true words
    come out."""
    scenes = simulate_experiment1(3, seed=0)
    names, utts = corpus_phonemes(scenes)
    sents = [s.utterance.transcript for s in scenes.scenes]
    words = sorted({w for s in sents for w in s.split()})
    lex = Lexicon(build_lexicon(words))
    lm = KneserNeyLM.fit(sents, vocab=lex.words)
    kw = recognition_kwargs(load_config().recognition)
    lats = SimulatedRecognizer(per=0.2).recognize_corpus(utts, names, seed=0)
    t = time.perf_counter()
    recs = recognize_corpus(lats, lex, lm, **kw)
    assert time.perf_counter() - t < 5.0
    assert all(len(r.nbest) == kw["n_best"] for r in recs)
    clean = SimulatedRecognizer(per=0.0).recognize_corpus(utts, names, seed=0)
    best = [r.best for r in recognize_corpus(clean, lex, lm, **kw)]
    assert best == [tuple(s.split()) for s in sents]


def test_beam_keeps_the_best_path():
    scenes = simulate_experiment1(3, seed=1, per_concept=3)
    names, utts = corpus_phonemes(scenes)
    lex = Lexicon(build_lexicon({w for s in scenes.scenes for w in s.utterance.transcript.split()}))
    lm = KneserNeyLM.fit([s.utterance.transcript for s in scenes.scenes], vocab=lex.words)
    for lat in SimulatedRecognizer(per=0.2).recognize_corpus(utts, names, seed=1):
        exact, pruned = recognize(lat, lex, lm, n_best=1), recognize(lat, lex, lm, n_best=1, beam=15.0)
        assert pruned.word_lattice.n_arcs <= exact.word_lattice.n_arcs
        assert pruned.nbest[0][1] == pytest.approx(exact.nbest[0][1])
