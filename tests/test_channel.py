"""The segmenter's substitution channel (lexicon/channel.py): which variants a spelling may
stand for, the extra segments' layout and scores, and that the sampler then reads a
misspelling as the word the corpus says elsewhere."""

from __future__ import annotations

import numpy as np
import pytest

from rescam.config import ConfigError, load_config
from rescam.lexicon.channel import (ChannelSettings, add_channel, channel_closeness, close_units,
                                   pronunciation_variants, single_phoneme_units, utterance_counts, variant_table)
from rescam.lexicon.lattice import Lattice
from rescam.lexicon.ngram import KneserNeyLM
from rescam.lexicon.phonemes import JULIUS_PHONEMES, romaji_to_phonemes, syllabify
from rescam.lexicon.pipeline import settings_from_config, syllable_units
from rescam.lexicon.recognition import Lexicon, build_lexicon, recognize, syllable_lexicon
from rescam.lexicon.recognizer import SimulatedRecognizer
from rescam.lexicon.segmenter import Segmenter, SegmenterSettings
from rescam.lexicon.segmenter_reference import ReferenceSegmenter
from rescam.lexicon.segments import Vocabulary, corpus_segments, text_lattice

LEX = syllable_lexicon()
SYLL = tuple(LEX)


def _corpus(utterances, eps=0.05, **kw):
    vocab = Vocabulary(SYLL)
    corpus = corpus_segments([text_lattice(u, f"u{n}") for n, u in enumerate(utterances)], vocab, max_units=4)
    close = close_units(LEX.values())
    return vocab, corpus, close, ChannelSettings(eps=eps, **kw)


def _word(vocab, *sylls):
    return vocab.lookup(sylls)


def test_close_units_are_one_phoneme_apart():
    close = close_units(LEX.values())
    i = {u: k for k, u in enumerate(SYLL)}
    assert close[i["hi"], i["fi"]] and close[i["fi"], i["hi"]]    # h / f
    assert close[i["ri"], i["di"]]                                 # r / d
    assert close[i["hi"], i["i"]]                                  # a deleted consonant
    assert close[i["da"], i["do"]]                                 # a / o
    assert not close[i["da"], i["ri"]]                             # two phonemes apart
    assert not close.diagonal().any()
    assert (close == close.T).all()


def test_variant_table_takes_widespread_words_one_unit_away():
    utts = [("hi", "da", "ri")] * 4 + [("hi", "da", "di")] * 2 + [("ma", "e")] * 3 + [("mo", "e"), ("hi", "ri", "ri")]
    vocab, corpus, close, ch = _corpus(utts)
    off, flat, _ = variant_table(corpus, vocab, close, ch)
    var = {vocab.spell(s): [vocab.spell(int(w)) for w in flat[off[s]:off[s + 1]]] for s in range(len(vocab))
           if off[s + 1] > off[s]}
    assert "hidari" in var["hidadi"]          # said in 4 lattices: may be intended
    assert "hidadi" not in var.get("hidari", [])   # said in 2 < min_utterances = 3: may not
    assert var["moe"] == ["mae"]
    assert "dari" in var["dadi"]              # fragments have variants too
    # one unit apart but not one phoneme apart ('ri' / 'da'): not a variant
    assert "hidari" not in var.get("hiriri", [])
    assert "hidari" in var["hidadi"] and "hiriri" in {vocab.spell(s) for s in range(len(vocab))}
    counts = utterance_counts(corpus, len(vocab))
    assert counts[_word(vocab, "hi", "da", "ri")] == 4 and counts[_word(vocab, "hi", "da", "di")] == 2
    # min_units: single syllables never stand for another word
    assert all(off[s + 1] == off[s] for s in range(len(vocab)) if len(vocab.words[s]) < 2)


def test_variant_table_limits_and_orders_variants():
    # 'ka' + 5 close vowels/consonants: 'kae', 'kai', ... each said in 3+ lattices
    many = [("ka", v) for v in ("a", "i", "u", "e", "o")]
    utts = [u for u in many for _ in range(3 + many.index(u))] + [("ka", "ka")]
    vocab, corpus, close, ch = _corpus(utts, variants=2)
    off, flat, _ = variant_table(corpus, vocab, close, ch)
    s = _word(vocab, "ka", "ka")
    got = [vocab.spell(int(w)) for w in flat[off[s]:off[s + 1]]]
    # 'kaka' is one phoneme from 'kaa' (k deleted) only; 'kai' etc. are two away
    assert got == ["kaa"]
    s = _word(vocab, "ka", "a")
    got = [vocab.spell(int(w)) for w in flat[off[s]:off[s + 1]]]
    assert got == ["kao", "kae"]              # the two most widespread, in that order


def test_add_channel_layout_and_scores():
    utts = [("hi", "da", "ri")] * 4 + [("hi", "da", "di"), ("mo", "e", "hi")] + [("ma", "e")] * 3
    vocab, corpus, close, ch = _corpus(utts, eps=0.05)
    aug = add_channel(corpus, vocab, close, ch)
    off, flat, _ = variant_table(corpus, vocab, close, ch)
    n_extra = int(np.sum(off[corpus.seg_word + 1] - off[corpus.seg_word]))
    assert n_extra > 0 and len(aug.seg_word) == len(corpus.seg_word) + n_extra
    for n in range(aug.n_utterances):
        a, b = aug.seg_off[n], aug.seg_off[n + 1]
        a0, b0 = corpus.seg_off[n], corpus.seg_off[n + 1]
        st, en, wd, ac = aug.seg_start[a:b], aug.seg_end[a:b], aug.seg_word[a:b], aug.seg_ac[a:b]
        assert (np.diff(st) >= 0).all()                         # sorted by start, as ffbs reads them
        nn = aug.n_nodes[n]
        ptr = aug.out_ptr[aug.node_off[n] + n: aug.node_off[n + 1] + n + 1]
        np.testing.assert_array_equal(np.diff(ptr), np.bincount(st, minlength=nn))
        iptr = aug.in_ptr[aug.node_off[n] + n: aug.node_off[n + 1] + n + 1]
        ends = en[aug.in_idx[a:b]]
        assert (np.diff(ends) >= 0).all() and (np.diff(iptr) == np.bincount(en, minlength=nn)).all()
        # every original segment is kept; every extra one copies a segment's nodes at ac + log eps
        orig = {(int(s), int(e), int(w)): float(x) for s, e, w, x in zip(corpus.seg_start[a0:b0], corpus.seg_end[a0:b0],
                                                                       corpus.seg_word[a0:b0], corpus.seg_ac[a0:b0])}
        new = [(int(s), int(e), int(w), float(x)) for s, e, w, x in zip(st, en, wd, ac)]
        assert set(orig) <= {t[:3] for t in new}
        for s, e, w, x in new:
            if (s, e, w) in orig and orig[(s, e, w)] == x:
                continue
            src = [k for k, v in orig.items() if k[0] == s and k[1] == e
                   and w in flat[off[k[2]]:off[k[2] + 1]]]
            assert src, (n, s, e, vocab.spell(w))
            assert x == pytest.approx(orig[src[0]] + np.log(0.05))
    # 'hidadi' (utterance 4) may now be read as 'hidari' over the same three nodes
    hidari = _word(vocab, "hi", "da", "ri")
    a, b = aug.seg_off[4], aug.seg_off[5]
    assert any(w == hidari and s == 0 and e == 3 for s, e, w in zip(aug.seg_start[a:b], aug.seg_end[a:b],
                                                                     aug.seg_word[a:b]))
    assert add_channel(corpus, vocab, close, ChannelSettings(eps=0.0)) is corpus


def test_segmenter_reads_a_misspelling_as_the_corpus_word():
    # 'hidari' in 12 utterances, 'hidadi' (one misrecognised unit) in 3, each in a carrier phrase.
    # Without the channel no list can hold 'hidari' in a 'hidadi' utterance (it is not spelled
    # there); with it the sampler may read it so, and the word model (12 tokens of 'hidari'
    # against a new type) makes that the likelier reading. Fixed seeds; 4 chains x 30 sweeps.
    carrier = [("ko", "ko", "wa"), ("so", "re", "wa"), ("a", "re", "ga")]
    utts = [carrier[n % 3] + ("hi", "da", "ri") for n in range(12)]
    utts += [carrier[n % 3] + ("hi", "da", "di") for n in range(3)]
    lex = syllable_lexicon()

    def lists(eps):
        s = SegmenterSettings(sweeps=30, channel=ChannelSettings(eps=eps))
        seg = Segmenter(tuple(lex), s, n_chains=4, seed=3, unit_phonemes=tuple(lex.values()))
        seg.set_text(utts)
        seg.run()
        return seg.lists().words

    def read(words, utts):     # share of those utterances whose words spell 'hidari' (whole or glued)
        return np.mean([("hidari" in "".join(lst[n])) for lst in words for n in utts])

    off, on = lists(0.0), lists(0.05)
    assert read(off, range(12, 15)) == 0.0
    # observed 1.0 with these seeds; 0.75 would allow one chain in four to read the spelling as it is
    assert read(on, range(12, 15)) >= 0.75
    assert read(on, range(12)) == 1.0         # the 'hidari' utterances keep their word


def _table(vocab, corpus, close, ch):
    single = single_phoneme_units(SYLL, LEX.values())
    off, flat, _ = variant_table(corpus, vocab, close, ch, single)
    return {vocab.spell(s): [vocab.spell(int(w)) for w in flat[off[s]:off[s + 1]]] for s in range(len(vocab))
            if off[s + 1] > off[s]}


def test_deletions_stand_for_a_word_one_single_phoneme_unit_longer():
    # 'ushiro' whole in 6 lattices, with its 'u' deleted in 2: 'shiro' is in all 8 (a suffix in 6)
    utts = ([("u", "shi", "ro")] * 6 + [("shi", "ro")] * 2 + [("ko", "u", "ba", "N")] * 4 + [("ko", "ba", "N")]
            + [("hi", "da", "ri")] * 4 + [("hi", "da")] + [("ku", "u", "u")] * 3)
    vocab, corpus, close, ch = _corpus(utts, deletion_share=0.5)
    var = _table(vocab, corpus, close, ch)
    assert "ushiro" in var["shiro"]              # 6 >= 0.5 * 8: the fragment is mostly said whole
    assert "koubaN" in var["kobaN"]              # an inner 'u' deleted
    assert "koubaN" in var["kouba"]              # a final 'N' deleted (4 >= 0.5 * 4)
    assert "hidari" not in var.get("hida", [])   # 'ri' is two phonemes: not one deleted phoneme
    assert "shiro" not in var.get("ushiro", [])  # the channel never drops a unit from a spelling
    assert var["kuu"].count("kuuu") == 1         # either 'u' deleted gives 'kuu': one pair
    strict = _table(*_corpus(utts, deletion_share=0.9))
    assert "ushiro" not in strict.get("shiro", [])   # 6 < 0.9 * 8
    assert "koubaN" in strict["kobaN"]               # 4 >= 0.9 * 1
    # without deletions the table is the substitution channel's alone, as before
    off_ = _table(*_corpus(utts))
    n_units = lambda w: len(syllabify(romaji_to_phonemes(w)))                    # noqa: E731
    assert all(n_units(w) == n_units(s) for s, ws in off_.items() for w in ws)
    assert "ushiro" not in off_.get("shiro", [])
    with pytest.raises(ValueError, match="single-phoneme"):
        variant_table(corpus, vocab, close, ch)


def test_insertions_stand_for_a_word_one_single_phoneme_unit_shorter():
    # 'tsukue' whole in 6 lattices, with an inserted 'u' in 2 ('tsukuue') and an inserted 'i' after
    # it in 1 ('tsukuei'); 'ushiro' in 4, with an inserted consonant in 1 ('u s shi ro')
    utts = ([("tsu", "ku", "e")] * 6 + [("tsu", "ku", "u", "e")] * 2 + [("tsu", "ku", "e", "i")]
            + [("tsu", "ku", "ne")] + [("u", "shi", "ro")] * 4 + [("u", "s", "shi", "ro")]
            + [("ma", "e")] * 3 + [("ma", "e", "e")] * 4 + [("ki", "ku", "u")] * 3)
    vocab, corpus, close, ch = _corpus(utts, eps=0.02, insertions=True)
    var = _table(vocab, corpus, close, ch)
    assert "tsukue" in var["tsukuue"]            # an inner inserted vowel
    assert "tsukue" in var["tsukuei"]            # a final one
    assert "ushiro" in var["usshiro"]            # a consonant that became a unit of its own
    assert "tsuku" not in var.get("tsukune", [])   # 'ne' is two phonemes: not one inserted phoneme
    assert "mae" in var["maee"]                  # 'mae' is in every lattice of 'maee' and 3 more
    assert "kiku" not in var.get("kikuu", [])    # only inside 'kikuu': in as many lattices, not more
    off, flat, edits = variant_table(corpus, vocab, close, ch, single_phoneme_units(SYLL, LEX.values()))
    s = _word(vocab, "tsu", "ku", "u", "e")
    assert len(edits[off[s]:off[s + 1]]) and (edits[off[s]:off[s + 1]] == 1).all()   # one edit: weight eps
    # without the key no spelling stands for a shorter word
    plain = _table(*_corpus(utts, eps=0.02))
    n_units = lambda w: len(syllabify(romaji_to_phonemes(w)))                    # noqa: E731
    assert all(n_units(w) == n_units(s) for s, ws in plain.items() for w in ws)
    with pytest.raises(ValueError, match="single-phoneme"):
        variant_table(corpus, vocab, close, ch)


def test_two_edits_for_long_spellings_at_eps_squared():
    # 'pasokoN' whole in 5 lattices; 'pazogoN' (s/z and k/g) in 1; 'hidari' 4 / 'fidadi' 1;
    # 'pazokoN' in 3: one unit from 'pazogoN', rarer than 'pasokoN' two units away
    utts = ([("pa", "so", "ko", "N")] * 5 + [("pa", "zo", "go", "N"), ("pa", "so", "go", "N")]
            + [("hi", "da", "ri")] * 4 + [("fi", "da", "di")] + [("pa", "zo", "ko", "N")] * 3)
    vocab, corpus, close, ch = _corpus(utts, two_edit_units=4)
    single = single_phoneme_units(SYLL, LEX.values())
    off, flat, edits = variant_table(corpus, vocab, close, ch, single)
    var = {vocab.spell(s): dict(zip([vocab.spell(int(w)) for w in flat[off[s]:off[s + 1]]], edits[off[s]:off[s + 1]]))
           for s in range(len(vocab)) if off[s + 1] > off[s]}
    assert var["pazogoN"]["pasokoN"] == 2 and var["pasogoN"]["pasokoN"] == 1
    assert "hidari" not in var.get("fidadi", {})              # 3 units < two_edit_units = 4
    assert list(var["pazogoN"]) == ["pazokoN", "pasokoN"]      # the closest first, then the commonest
    three = _table(*_corpus(utts, two_edit_units=3))
    assert "hidari" in three["fidadi"]
    assert "pasokoN" not in _table(*_corpus(utts)).get("pazogoN", [])     # off by default
    # the extra segment of a two-unit variant pays eps twice
    aug = add_channel(corpus, vocab, close, ch, single)
    n, pk = 5, _word(vocab, "pa", "so", "ko", "N")
    a, b = aug.seg_off[n], aug.seg_off[n + 1]
    a0, b0 = corpus.seg_off[n], corpus.seg_off[n + 1]
    whole = [x for s_, e, w, x in zip(aug.seg_start[a:b], aug.seg_end[a:b], aug.seg_word[a:b], aug.seg_ac[a:b])
             if w == pk and s_ == 0 and e == 4]
    own = [x for s_, e, x in zip(corpus.seg_start[a0:b0], corpus.seg_end[a0:b0], corpus.seg_ac[a0:b0]) if s_ == 0 and e == 4]
    assert whole == [pytest.approx(own[0] + 2 * np.log(0.05))]
    with pytest.raises(ValueError, match="segmentation.channel_two_edit_units"):
        ChannelSettings(eps=0.0, two_edit_units=4)
    with pytest.raises(ValueError, match="segmentation.channel_two_edit_units"):
        ChannelSettings(eps=0.1, two_edit_units=1)


_CARRIERS = [("ko", "ko", "wa"), ("so", "re", "wa"), ("a", "re", "ga")]


def _after_carriers(whole, variant):
    """12 utterances of ``whole`` and 3 of ``variant``, each after one of three carriers."""
    return [_CARRIERS[n % 3] + whole for n in range(12)] + [_CARRIERS[n % 3] + variant for n in range(3)]


def _channel_lists(utts, **channel):
    """The word lists of 4 chains x 30 sweeps (fixed seed) with the channel at eps 0.05."""
    s = SegmenterSettings(sweeps=30, channel=ChannelSettings(eps=0.05, **channel))
    seg = Segmenter(SYLL, s, n_chains=4, seed=3, unit_phonemes=tuple(LEX.values()))
    seg.set_text(utts)
    seg.run()
    return seg.lists().words


def _spelled(words, word: str, utts) -> float:
    """Share of those utterances whose words spell ``word`` (whole or glued)."""
    return np.mean([(word in "".join(lst[n])) for lst in words for n in utts])


def test_segmenter_reads_a_deleted_unit_as_the_corpus_word():
    # 'ushiro' in 12 utterances, 'shiro' (its 'u' deleted) in 3, after a carrier. Without deletions
    # no list can hold 'ushiro' in a 'shiro' utterance; with them the word model (12 tokens of
    # 'ushiro' against a new type) makes that the likelier reading. Fixed seeds; 4 chains x 30 sweeps.
    utts = _after_carriers(("u", "shi", "ro"), ("shi", "ro"))

    def split_u(words):        # utterances with 'u' as a word of its own: 'ushiro' cut as 'u shiro'
        return sum("u" in lst[n] for lst in words for n in range(len(utts)))

    off, on = _channel_lists(utts, deletion_share=0.0), _channel_lists(utts, deletion_share=0.5)
    assert _spelled(off, "ushiro", range(12, 15)) == 0.0
    # observed 11 of 12 with these seeds (two chains glue 'wa' to the word, and read 'gashiro' as
    # it is once); 0.75 allows one chain in four to read every spelling as it is
    assert _spelled(on, "ushiro", range(12, 15)) >= 0.75
    # without deletions one chain of these four cuts the 12 whole words as 'u shiro' (the failure
    # of Experiment I's 'shiro' trials); with them none does
    assert split_u(off) >= 12 and split_u(on) == 0


def test_segmenter_reads_an_inserted_unit_as_the_corpus_word():
    # 'hidari' in 12 utterances, 'hidauri' (a vowel inserted, a unit of its own) in 3, after a
    # carrier. Without insertions no list can spell 'hidari' there (the units join to 'hidauri'
    # whatever the cut); with them the word model (12 tokens of 'hidari' against a new type)
    # makes it the likelier reading. Fixed seeds; 4 chains x 30 sweeps, as the deletion test.
    utts = _after_carriers(("hi", "da", "ri"), ("hi", "da", "u", "ri"))
    assert _spelled(_channel_lists(utts, insertions=False), "hidari", range(12, 15)) == 0.0
    # observed 12 of 12 with these seeds (two chains glue the carrier's 'wa' / 'ga' on, in every
    # utterance alike); 0.75 allows one chain in four to read every spelling as it is
    assert _spelled(_channel_lists(utts, insertions=True), "hidari", range(12, 15)) >= 0.75


def test_reference_follows_numba_chain_with_the_channel():
    rec = SimulatedRecognizer(per=0.2, density=1.5)
    utts = [("k", "o", "k", "o", "w", "a", "m", "a", "e"), ("k", "o", "k", "o", "w", "a", "m", "o", "e")] * 3
    lats = [rec.lattice(u, seed=n, name=f"u{n}") for n, u in enumerate(utts)]
    s = SegmenterSettings(max_units=6, resample_hyper=False, type_moves=0,
                          channel=ChannelSettings(eps=0.05, min_utterances=2))
    a = Segmenter(JULIUS_PHONEMES, s, n_chains=2, seed=5)
    b = ReferenceSegmenter(JULIUS_PHONEMES, s, seed=5)
    a.set_corpus(lats)
    b.set_corpus(lats)
    assert len(a.corpus.seg_word) > len(corpus_segments([lat.remove_epsilons() for lat in lats], Vocabulary(JULIUS_PHONEMES),
                                                         max_units=6).seg_word)
    np.testing.assert_allclose(a.run(3)[0], b.run(3)[0], rtol=1e-12)
    assert a.lists().words[0] == b.lists().words[0]


def test_channel_settings_errors_name_the_field():
    with pytest.raises(ValueError, match="segmentation.channel_eps"):
        ChannelSettings(eps=1.0)
    with pytest.raises(ValueError, match="segmentation.channel_variants"):
        ChannelSettings(eps=0.1, variants=0)
    with pytest.raises(ConfigError, match="channel_eps"):
        load_config(None, {"segmentation.channel_eps": -0.1})
    with pytest.raises(ValueError, match="unit_phonemes"):
        channel_closeness(("a", "b"), [("a",)])
    with pytest.raises(ValueError, match="segmentation.channel_deletion_share"):
        ChannelSettings(eps=0.0, deletion_share=0.5)
    with pytest.raises(ValueError, match="segmentation.channel_deletion_share"):
        ChannelSettings(eps=0.1, deletion_share=1.5)
    with pytest.raises(ConfigError, match="channel_deletion_share"):
        load_config(None, {"segmentation.channel_deletion_share": 0.5})
    with pytest.raises(ConfigError, match="channel_two_edit_units"):
        load_config(None, {"segmentation.channel_eps": 0.02, "segmentation.channel_two_edit_units": 1})
    with pytest.raises(ConfigError, match="channel_two_edit_units"):
        load_config(None, {"segmentation.channel_two_edit_units": 4})
    with pytest.raises(ConfigError, match="channel_insertions"):
        load_config(None, {"segmentation.channel_insertions": True})
    with pytest.raises(ValueError, match="segmentation.channel_insertions"):
        ChannelSettings(eps=0.0, insertions=True)
    assert settings_from_config(load_config(None, {"segmentation.channel_eps": 0.02,
                                                   "segmentation.channel_insertions": True})).channel.insertions
    cfg = load_config(None, {"segmentation.channel_eps": 0.02, "segmentation.channel_variants": 2})
    ch = settings_from_config(cfg).channel
    assert ch == ChannelSettings(eps=0.02, variants=2, min_utterances=3, min_units=2)
    assert syllable_units() == SYLL


def _variants(sentences, **kw):
    out = pronunciation_variants([u.split() for u in sentences], LEX.values(), ChannelSettings(**kw))
    return {w: sorted("".join(p) for p in ps) for w, ps in out.items()}


def test_pronunciation_variants_follow_the_segmenters_rules():
    """The final recognition's variants: one close unit away, toward the more widespread word."""
    said = (["hidari dane"] * 4 + ["hideri dane", "kaki dane"] + ["kaki"] * 4 + ["kake"] * 4 + ["tsukue"] * 2
            + ["migi", "mini"] * 3)
    var = _variants(said, eps=0.02)
    assert {"hideri", "fidari", "hidadi", "hidaru", "hidar"} <= set(var["hidari"])     # said less often
    assert "hiriri" not in var["hidari"]            # 'ri' / 'da': two phonemes apart
    assert "kake" in var["kaki"] and "kaki" not in var.get("kake", [])    # toward the commoner only
    assert "hideri" not in var                           # said once
    assert "mini" not in var["migi"] and "migi" not in var["mini"]    # said as often as each other
    assert "tsukue" not in var                           # in 2 sentences < channel_min_utterances
    assert "kaka" in var["kaki"] and "kaka" in var["kake"]
    one = _variants(said, eps=0.02, variants=1)
    assert "kaka" in one["kaki"] and "kaka" not in one.get("kake", [])   # the most widespread keeps it
    assert _variants(said, eps=0.02, min_units=4) == {}
    assert _variants(said, eps=0.0) == {}
    raw = pronunciation_variants([u.split() for u in said], LEX.values(), ChannelSettings(eps=0.02))
    units = lambda phones: len(syllabify(tuple(phones)))                          # noqa: E731
    assert all(units(p) == units(romaji_to_phonemes(w)) for w, ps in raw.items() for p in ps)  # no deletions


def test_pronunciation_variants_with_deletions():
    said = ["ushiro dane"] * 6 + ["shiro dane"] * 2 + ["hidari"] * 4 + ["hida"] * 2
    var = _variants(said, eps=0.02, deletion_share=0.5)
    assert "shiro" in var["ushiro"]             # 6 >= 0.5 * 2
    assert "hida" not in var["hidari"]          # 'ri' is two phonemes
    assert "shiro" not in _variants(said, eps=0.02, deletion_share=0.5, min_units=3).get("ushiro", [])
    assert "shiro" not in _variants(["ushiro"] * 3 + ["shiro"] * 7, eps=0.02, deletion_share=0.5).get("ushiro", [])
    assert "shiro" not in _variants(said, eps=0.02).get("ushiro", [])


def test_lexicon_reads_a_variant_at_the_channels_weight():
    lat = Lattice.linear(romaji_to_phonemes("hideri"), ac=-np.linspace(0.1, 0.6, 6), name="u0")
    plain = Lexicon(build_lexicon(["hidari"]))
    lex = Lexicon(build_lexicon(["hidari"]), variants={"hidari": ["hideri"]}, variant_score=np.log(0.02))
    whole = [(v, w, s) for v, w, s in lex.match(lat)[0] if w == "hidari"]
    assert whole == [(6, "hidari", pytest.approx(float(lat.ac.sum()) + np.log(0.02)))]
    assert not [w for _, w, _ in plain.match(lat)[0] if w == "hidari"]
    twice = Lexicon(build_lexicon(["hidari"]), variants={"hidari": ["hideri", "hideri"]}, variant_score=-3.0)
    arcs = [s for v, w, s in twice.match(lat)[0] if w == "hidari"]       # two pronunciations, one arc
    assert arcs == [pytest.approx(float(lat.ac.sum()) - 3.0 + np.log(2.0))]
    lm = KneserNeyLM.fit(["hidari dane"] * 3, vocab=build_lexicon(["hidari", "dane"]))
    assert recognize(lat, lex, lm).best == ("hidari",)
    assert "hidari" not in recognize(lat, plain, lm).best
    with pytest.raises(ValueError, match="variants\\['mae'\\]"):
        Lexicon(build_lexicon(["hidari"]), variants={"mae": ["mai"]})


def test_final_recognition_uses_the_channel_when_asked():
    """Algorithm 1's final step (Fig. 4C) reads 'hideri' as the selected list's 'hidari'."""
    from rescam.inference.iterative import recognize_words

    sentences = [["hidari", "dane"]] * 4
    words = ("hidari", "dane")
    lm = KneserNeyLM.fit([" ".join(s) for s in sentences], vocab=build_lexicon(words))
    phon = [Lattice.linear(romaji_to_phonemes("hideridane"), ac=np.full(10, -0.2), name="u0")]
    on = load_config(None, {"segmentation.channel_eps": 0.02, "iterative.final_channel": True})
    off = load_config(None, {"segmentation.channel_eps": 0.02})
    assert recognize_words(phon, on, lm, words, sentences) == [["hidari", "dane"]]
    assert "hidari" not in recognize_words(phon, off, lm, words, sentences)[0]
    with pytest.raises(ConfigError, match="segmentation.channel_eps"):
        load_config(None, {"iterative.final_channel": True})


def test_module_example_runs():
    import doctest

    import rescam.lexicon.channel as channel

    result = doctest.testmod(channel)
    assert result.attempted >= 2 and result.failed == 0
