"""N-gram LMs (rescam.lexicon.ngram): normalisation, hand-computed values, states, class LM."""

import itertools
import math

import numpy as np
import pytest

from rescam.config import load_config
from rescam.lexicon.ngram import (BOS, EOS, ClassNGramLM, KneserNeyLM, UniformLM, WittenBellLM, fit_lm,
                                  lm_from_config, sentence_logprob)

SENTS = ["kokowa mae dane", "kokowa migi desu", "hidari dane", "konobashowa ushiro",
         "kokowa mae dayo", "mae niiruyo"]
LOC = ("mae", "migi", "hidari", "ushiro")
VOCAB = ("ko", "wa", "kokowa", "mae", "migi", "hidari", "ushiro", "dane", "desu", "dayo", "konobashowa",
         "niiruyo", "unseen")
HISTORIES = [(), ("kokowa",), ("kokowa", "mae"), ("mae", "dane"), ("ko", "wa"), ("unseen",),
             ("wa", "kokowa"), ("hidari",), ("desu", "desu")]


def _models():
    return {
        "uniform": UniformLM(VOCAB),
        **{f"kn{n}": KneserNeyLM.fit(SENTS, order=n, vocab=VOCAB) for n in (1, 2, 3)},
        **{f"wb{n}": WittenBellLM.fit(SENTS, order=n, vocab=VOCAB) for n in (1, 2, 3)},
        "class_kn": ClassNGramLM.fit(SENTS, {w: "<LOC>" for w in LOC}, vocab=VOCAB),
        "class_wb": ClassNGramLM.fit(SENTS, {w: "<LOC>" for w in LOC}, vocab=VOCAB, smoothing="witten_bell"),
    }


@pytest.mark.parametrize("name", list(_models()))
def test_distributions_sum_to_one_over_vocab_and_eos(name):
    lm = _models()[name]
    assert set(lm.vocab) >= set(VOCAB)
    for h in HISTORIES:
        probs = np.array([math.exp(lm.logprob(w, h)) for w in lm.vocab + (EOS,)])
        assert probs.sum() == pytest.approx(1.0, abs=1e-9), h
        assert np.all(probs > 0)                     # every lexicon word keeps some mass


def test_kneser_ney_hand_computed():
    """Corpus {a b, a c}, vocab {a, b, c}, D = 0.75.  Continuation counts N1+(. w): a 1 (<s>),
    b 1, c 1, </s> 2 -> total 5, 4 types; p1(w) = max(N1+ - D, 0)/5 + D*4/5 * 1/4."""
    bi = KneserNeyLM.fit(["a b", "a c"], order=2, discount=0.75)
    p1 = {"a": 0.2, "b": 0.2, "c": 0.2, EOS: 0.4}
    assert math.exp(bi.logprob("b", ("a",))) == pytest.approx(0.25 / 2 + 0.75 * 2 / 2 * p1["b"])   # 0.275
    assert math.exp(bi.logprob("a", ("a",))) == pytest.approx(0.75 * p1["a"])                      # 0.15
    assert math.exp(bi.logprob(EOS, ("a",))) == pytest.approx(0.75 * p1[EOS])                      # 0.3
    assert math.exp(bi.logprob("a", ())) == pytest.approx(1.25 / 2 + 0.75 / 2 * p1["a"])           # 0.7
    assert math.exp(bi.logprob(EOS, ("b",))) == pytest.approx(0.25 + 0.75 * p1[EOS])               # 0.55
    tri = KneserNeyLM.fit(["a b", "a c"], order=3, discount=0.75)
    p2 = 0.25 / 2 + 0.75 * 2 / 2 * p1["b"]          # continuation counts of "a b", "a c" are 1 each
    assert math.exp(tri.logprob("b", ("a",))) == pytest.approx(0.25 / 2 + 0.75 * p2)               # 0.33125


def test_witten_bell_hand_computed():
    """Unigram counts a 2, b 1, c 1, </s> 2 (N 6, T 4): p1(b) = (1 + 4/4) / 10 = 0.2;
    p(b | a) = (1 + 2 * 0.2) / (2 + 2) = 0.35."""
    wb = WittenBellLM.fit(["a b", "a c"], order=2)
    assert math.exp(wb.logprob("b", ("a",))) == pytest.approx(0.35)


@pytest.mark.parametrize("name", ["kn3", "wb3", "class_kn"])
def test_states_are_exact(name):
    """Merged states predict exactly like the full history (back-off to the seen suffix)."""
    lm = _models()[name]
    words = ("kokowa", "mae", "dane", "unseen", "ko", "migi")
    for seq in itertools.product(words, repeat=3):
        state = lm.initial_state()
        for i, w in enumerate(seq):
            assert lm.logprob_state(w, state) == pytest.approx(lm.logprob(w, seq[:i]), abs=1e-12)
            state = lm.next_state(state, w)
        assert lm.logprob_state(EOS, state) == pytest.approx(lm.logprob(EOS, seq), abs=1e-12)
    assert sentence_logprob(lm, ("kokowa", "mae")) == pytest.approx(
        lm.logprob("kokowa", ()) + lm.logprob("mae", ("kokowa",)) + lm.logprob(EOS, ("kokowa", "mae")))


def test_trained_sentence_beats_shuffled():
    lm = KneserNeyLM.fit(SENTS * 3, vocab=VOCAB)
    assert sentence_logprob(lm, ("kokowa", "mae", "dane")) > sentence_logprob(lm, ("dane", "mae", "kokowa")) + 3


def test_uniform_lm():
    lm = UniformLM(VOCAB)
    assert lm.logprob("mae", ("x", "y")) == pytest.approx(-math.log(len(VOCAB) + 1))
    assert lm.logprob("not-a-word") == -math.inf
    assert lm.order == 1 and lm.initial_state() == ()


def test_class_lm_shares_the_class_probability():
    """Sec. 3.3.4: every location word gets p(<LOC> | class history) * p(word | <LOC>)."""
    lm = ClassNGramLM.fit(SENTS, {w: "<LOC>" for w in LOC + ("hoka",)}, vocab=VOCAB)
    assert math.exp(lm.emission["hoka"]) > 0                         # never said, still some mass
    assert sum(math.exp(lm.emission[w]) for w in LOC + ("hoka",)) == pytest.approx(1.0)
    assert lm.emission["dane"] == 0.0                                 # singleton class
    # relative frequency + 0.1: mae 3, migi 1, hidari 1, ushiro 1, hoka 0 -> total 6.5
    assert math.exp(lm.emission["mae"]) == pytest.approx(3.1 / 6.5)
    for h in [("kokowa",), (), ("hidari", "dane"), ("konobashowa",)]:
        cls_lp = lm.class_logprob("<LOC>", h)
        for w in LOC + ("hoka",):
            assert lm.logprob(w, h) == pytest.approx(cls_lp + lm.emission[w])
    # the location words share the next state: the history is over classes
    s = lm.initial_state()
    assert lm.next_state(lm.next_state(s, "kokowa"), "mae") == lm.next_state(lm.next_state(s, "kokowa"), "hoka")
    # after "kokowa", the location class is likely: that is the point of the class LM
    assert lm.class_logprob("<LOC>", ("kokowa",)) > math.log(0.5)


def test_lm_from_config():
    cfg = load_config().recognition
    assert isinstance(lm_from_config(cfg, SENTS, VOCAB), KneserNeyLM)
    assert isinstance(lm_from_config(cfg, SENTS, VOCAB, {w: "<LOC>" for w in LOC}), ClassNGramLM)
    wb = load_config(overrides={"recognition.smoothing": "witten_bell"}).recognition
    assert isinstance(lm_from_config(wb, SENTS, VOCAB), WittenBellLM)


def test_errors():
    with pytest.raises(ValueError, match="reserved"):
        KneserNeyLM.fit([("a", BOS)])
    with pytest.raises(ValueError, match="order"):
        KneserNeyLM.fit(SENTS, order=0)
    with pytest.raises(ValueError, match="discount"):
        KneserNeyLM.fit(SENTS, discount=1.5)
    with pytest.raises(ValueError, match="smoothing"):
        fit_lm(SENTS, smoothing="good_turing")
    with pytest.raises(ValueError, match="class name 'dane'"):
        ClassNGramLM.fit(SENTS, {"mae": "dane"})
    with pytest.raises(ValueError, match="vocab"):
        UniformLM([])
