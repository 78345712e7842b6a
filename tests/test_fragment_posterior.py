"""experiments/fragment_posterior.py: the three states it scores, and the corpus probability."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from rescam.lexicon.ffbs import add_path, remove_path
from rescam.lexicon.pipeline import syllable_units, text_units
from rescam.lexicon.segmenter import Segmenter, SegmenterSettings

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "fragment_posterior.py"
_spec = importlib.util.spec_from_file_location("fragment_posterior", _PATH)
fragment_posterior = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fragment_posterior)


def _segmenter(texts, segmentations):
    """A one-chain segmenter on 1-best text whose paths are set to ``segmentations`` (word lists)."""
    seg = Segmenter(syllable_units(), SegmenterSettings(sweeps=1, type_moves=0), n_chains=1, seed=0)
    seg.set_text(text_units(texts, "syllable"))
    seg.run()
    ch, c = seg.chains[0], seg.corpus
    for n, words in enumerate(segmentations):
        remove_path(ch.state, ch.path_words[n], ch.path_len[n])
        node = 0
        for i, word in enumerate(words):
            units = len(text_units([word], "syllable")[0])
            s0, s1 = c.seg_off[n], c.seg_off[n + 1]
            local = [s for s in range(s1 - s0) if c.seg_start[s0 + s] == node and c.seg_end[s0 + s] == node + units]
            ch.path_seg[n, i] = s0 + local[0]
            ch.path_words[n, i] = c.seg_word[s0 + local[0]]
            node += units
        ch.path_len[n] = len(words)
        add_path(ch.state, ch.path_words[n], ch.path_len[n])
    return seg, ch


def _spell(seg, words, n_words):
    return [seg.vocab.spell(int(w)) for w in words[:n_words]]


def test_the_whole_and_cut_states_change_only_the_sites():
    texts = ["pasokoN no mae", "pasokoN yori migi", "kokowa mae"]
    seg, ch = _segmenter(texts, [["pasokoN", "no", "mae"], ["paso", "koN", "yori", "migi"], ["kokowa", "mae"]])
    w = seg.vocab.lookup(text_units(["pasokoN"], "syllable")[0])
    found = fragment_posterior.states_at_sites(ch.state, seg.corpus, ch, w, 2)     # cut after 'paso'
    assert found is not None
    n_sites, whole_now, (x, whole, cut) = found
    assert (n_sites, whole_now) == (2, 1)
    spelled = {name: [_spell(seg, s[1][n], s[2][n]) for n in range(3)] for name, s in
               (("x", x), ("whole", whole), ("cut", cut))}
    assert spelled["x"] == [["pasokoN", "no", "mae"], ["paso", "koN", "yori", "migi"], ["kokowa", "mae"]]
    assert spelled["whole"] == [["pasokoN", "no", "mae"], ["pasokoN", "yori", "migi"], ["kokowa", "mae"]]
    assert spelled["cut"] == [["paso", "koN", "no", "mae"], ["paso", "koN", "yori", "migi"], ["kokowa", "mae"]]
    # cut after 'pa': the whole token is a site, the pair 'paso koN' is not one
    assert fragment_posterior.states_at_sites(ch.state, seg.corpus, ch, w, 1)[:2] == (1, 1)


def test_corpus_log_prob_restores_the_state_and_prefers_one_shared_type():
    """Four utterances with the same object word: one type of 'pasokoN' is cheaper under the HPY
    bigram than two types 'paso' + 'koN' (the base measure is paid for more units of spelling per
    type and the extra bigrams). If the whole / cut states were swapped, or the corpus estimate
    scored the state it holds instead of the one asked, the sign would flip or the two be equal."""
    texts = ["pasokoN no mae"] * 4
    seg, ch = _segmenter(texts, [["paso", "koN", "no", "mae"]] * 4)
    before = np.copy(ch.state.ctx_c)     # tokens per context; the seating is redrawn, so tables may differ
    w = seg.vocab.lookup(text_units(["pasokoN"], "syllable")[0])
    n_sites, whole_now, states = fragment_posterior.states_at_sites(ch.state, seg.corpus, ch, w, 2)
    assert (n_sites, whole_now) == (4, 0)
    rng = np.random.default_rng(0)
    lp = [fragment_posterior.score(seg, ch, s, rng, 20) for s in states]
    # measured at this seed: whole -63.7, cut -71.3, x -71.5. x and cut are the same segments,
    # so they differ only by the Monte-Carlo error of two 20-order estimates of one probability
    # (0.2 here; four identical utterances leave the seating little to vary), well inside 1 nat,
    # while whole against cut is 7.5 nats apart
    assert lp[1] > lp[2] + 1.0             # whole above cut
    assert abs(lp[0] - lp[2]) < 1.0        # x is the cut state: the same up to Monte-Carlo error
    assert np.array_equal(ch.state.ctx_c[: len(before)], before)   # the chain's words are back


def test_run_cell_scores_the_chains_of_the_last_iteration(tmp_path):
    """--cell on a tiny ReSCAM+O cell (test_iterative's settings: bookkeeping, not quality): one
    total per chain, and the selected chain's whole tokens are those of the last iteration's
    selected list, so the scored copy is the state the last lists came from."""
    from test_iterative import tiny_experiment2_config

    config, _ = tiny_experiment2_config(tmp_path)
    words = ["mae", "migi", "terebi", "tsukue"]
    rows, totals, result = fragment_posterior.run_cell(str(config), "", 0, words=words, repeats=2)
    last = result.iterations[-1]
    assert [t["chain"] for t in totals] == [0, 1, 2] and all(np.isfinite(t["score"]) for t in totals)
    said = [w for sentence in last.sentences for w in sentence]
    assert totals[last.selected]["whole_tokens"] == {w: said.count(w) for w in words}
    assert {r["chain"] for r in rows} <= {0, 1, 2} and {r["word"] for r in rows} <= set(words)
    table = fragment_posterior.chain_table(totals, last.selected).splitlines()
    assert table[0] == "| chain | log p(words) + acoustic | mae | migi | terebi | tsukue |"
    assert f"| {last.selected} (selected) |" in table[2 + last.selected]


@pytest.mark.parametrize("flag", [["--experiment", "1"], ["--seeds", "901"], ["--lists", "2"]])
def test_cell_refuses_the_arguments_it_would_ignore(flag, capsys):
    """--cell takes the data, seeds and chains from the cell; the first-iteration options are an
    error with it, not silently dropped."""
    with pytest.raises(SystemExit):
        fragment_posterior.main(["--cell", "configs/experiment2_block_beam.toml", *flag])
    assert f"{flag[0]}: not with --cell" in capsys.readouterr().err
