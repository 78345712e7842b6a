"""Does the segmentation model prefer a long word cut in two, or do the chains fail to find it whole?

Open question of docs/rescam_o.md and docs/algorithm1.md: the segmenter returns 'paso koN' for
'pasokoN' and 'hida ri' for 'hidari' even with block moves. Either the model (the HPY bigram with
its spelling model, times the lattice's acoustic scores) gives the cut state more probability, or
the sampler does not reach the whole-word state. This script compares the two directly.

For each data seed: simulate the scenes (Experiment I or II, J = 3), segment the first
iteration's lattices as Algorithm 1 does (``segment_scenes``, the default settings plus any
``--set``), and for every chain's final state and every true word w of at least two units, at
every cut point j, find the *sites* of (w, j) (``block_moves.find_sites``: tokens of w that the
lattice can cut after unit j, and adjacent pairs w1 w2 that the lattice can join into w). Three
states that differ only at the sites are scored:

- ``x``: the chain's state;
- ``whole``: every site as one token of w (over the same lattice span);
- ``cut``: every site as w1 w2 (through the split node of highest acoustic score).

``x`` is scored twice with fresh orders: ``estimate sd`` is the root mean square of the two
scores' difference over sqrt(2), the Monte-Carlo error of one score.

The score is log p(words) + acoustic score, p(words) the HPY bigram's probability of the whole
corpus at the chain's hyperparameters: the chain rule with seatings drawn as the words are added,
an unbiased estimate of the probability (sequential importance sampling with the predictive as
proposal), averaged over ``--repeats`` random orders in probability space (log-mean-exp).

Prints one Markdown row per (seed, chain, word, cut) with sites, and a summary per word: in how
many chains ``whole`` scores above ``cut``, and the mean difference (nats).

    .venv/bin/python experiments/fragment_posterior.py --experiment 2 --seeds 900 --lists 4
    .venv/bin/python experiments/fragment_posterior.py --experiment 2 --seeds 900 --set channel_eps=0.02

``--cell CONFIG --condition C --trial T`` reruns one cell of an experiment grid instead (the
grid's seeds, so its row) and scores the segmenter's K chains as they stand after the *last*
iteration's sweeps, the state the last lists came from (``run_algorithm1(on_segmented=...)``).
It also prints, per chain, the score of its whole state and how many tokens of each true word it
holds whole, with the list the selection took marked::

    .venv/bin/python experiments/fragment_posterior.py --cell configs/experiment2_block_beam.toml \\
        --condition ch002_del05_two4_lm2_crp01_final_spread_consensus_block20_beam96 --trial 6
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from collections import defaultdict

import numpy as np
from scipy.special import logsumexp

from rescam.config import load_config, setting
from rescam.grid import cell_inputs
from rescam.inference.iterative import run_algorithm1
from rescam.lexicon.block_moves import MERGED_SITE, find_sites
from rescam.lexicon.block_moves import _scratch as block_scratch
from rescam.lexicon.ffbs import add_path, remove_path
from rescam.lexicon.pipeline import segment_scenes
from rescam.lexicon.pitman_yor import grow, seed_numba
from rescam.lexicon.type_moves import _add_measure, _split_options
from rescam.scenes.simulate import TABLE11_OBJECT_WORDS, simulate_experiment1, simulate_experiment2

LOCATION = ("mae", "ushiro", "migi", "hidari")


def corpus_log_prob(st, held, held_lens, words, lens, rng, repeats: int) -> float:
    """log p(all utterances' words) under the HPY bigram, estimated by the chain rule over random
    orders.  ``st`` holds the words ``held`` on entry and on return."""
    N = len(lens)
    for n in range(N):
        remove_path(st, held[n], held_lens[n])
    draws = []
    for _ in range(repeats):
        order = rng.permutation(N)
        draws.append(sum(_add_measure(st, words[n], lens[n]) for n in order))
        for n in order[::-1]:
            remove_path(st, words[n], lens[n])
    for n in range(N):
        add_path(st, held[n], held_lens[n])
    return float(logsumexp(draws) - np.log(repeats))


def states_at_sites(st, c, ch, w, j):
    """(sites, already whole, [(segs, words, lens) of x, whole, cut]) or None without sites."""
    _, _, _, s_utt, s_pos, s_kind, s_seg, opt1, opt2, _ = block_scratch(c, ch.path_seg)
    k = find_sites(st, w, j, c.seg_off, c.node_off, c.seg_start, c.seg_end, c.seg_word, c.out_ptr, ch.path_seg,
                   ch.path_words, ch.path_len, s_utt, s_pos, s_kind, s_seg, opt1, opt2)
    if k == 0:
        return None
    at = {(int(s_utt[q]), int(s_pos[q])): (int(s_kind[q]), int(s_seg[q])) for q in range(k)}
    N = len(ch.path_len)
    out = []
    for form in ("x", "whole", "cut"):
        rows = [_form_row(st, c, ch, n, at, form, j, opt1, opt2) for n in range(N)]
        segs = np.zeros((N, ch.path_seg.shape[1] * 2), np.int64)       # every site cut fits
        for n, row in enumerate(rows):
            segs[n, :len(row)] = row
        out.append((segs, c.seg_word[segs], np.array([len(r) for r in rows], np.int64)))
    return k, int(np.sum(s_kind[:k] == MERGED_SITE)), out


def _form_row(st, c, ch, n, at, form, j, opt1, opt2) -> list[int]:
    """Utterance n's segments with every site of ``at`` in ``form`` ("x": as the chain has it)."""
    row, i = [], 0
    while i < ch.path_len[n]:
        site = at.get((n, i))
        if site is None or form == "x":
            row.append(int(ch.path_seg[n, i]))
            i += 1
            continue
        kind, g = site
        if form == "whole":
            row.append(g)
        else:
            m = _split_options(st, n, g, j, c.seg_off, c.node_off, c.seg_start, c.seg_end, c.seg_word,
                               c.out_ptr, opt1, opt2)
            best = max(range(m), key=lambda r: c.seg_ac[opt1[r]] + c.seg_ac[opt2[r]])
            row += [int(opt1[best]), int(opt2[best])]
        i += 1 if kind == MERGED_SITE else 2
    return row


def score(seg, ch, state, rng, repeats):
    """log p(words) + acoustic score of one state of chain ``ch``.  Bigram entries are never freed
    (``pitman_yor.grow``), so the state gets room for every add of the repeats first."""
    segs, words, lens = state
    w_off, w_units = seg.vocab.arrays()
    room = (repeats + 2) * (int(np.sum(lens)) + len(lens)) + 16
    ch.state = grow(ch.state, w_off, w_units, min_free_tables=room, min_free_entries=2 * room)
    ac = float(sum(np.sum(seg.corpus.seg_ac[segs[n, :lens[n]]]) for n in range(len(lens))))
    return corpus_log_prob(ch.state, ch.path_words, ch.path_len, words, lens, rng, repeats) + ac


def score_segmenter(seg, targets, rng, repeats: int, label: int) -> list[dict]:
    """One row per (chain, true word, cut point) with sites: the three states' scores (module
    docstring). ``label`` goes into each row's ``seed`` (the data seed, or the grid trial)."""
    c = seg.corpus
    spelled = defaultdict(list)        # one spelling, several unit sequences ('hi da ri', 'h i da ri')
    for w in range(2, len(seg.vocab)):
        spelled[seg.vocab.spell(w)].append(w)
    rows = []
    for k, ch in enumerate(seg.chains):
        for word in targets:
            for w, j in ((w, j) for w in spelled.get(word, ()) for j in range(1, len(seg.vocab.words[w]))):
                found = states_at_sites(ch.state, c, ch, w, j)
                if found is None:
                    continue
                n_sites, whole_now, states = found
                lp = [score(seg, ch, s, rng, repeats) for s in states + [states[0]]]
                units = [seg.vocab.units[u] for u in seg.vocab.words[w]]
                cut_word = f"{''.join(units[:j])} {''.join(units[j:])}"
                rows.append(dict(seed=label, chain=k, word=word, cut=cut_word, sites=n_sites,
                                 whole_now=whole_now, whole_minus_x=lp[1] - lp[0], cut_minus_x=lp[2] - lp[0],
                                 whole_minus_cut=lp[1] - lp[2], x_again_minus_x=lp[3] - lp[0]))
    return rows


def chain_totals(seg, targets, rng, repeats: int) -> list[dict]:
    """Per chain: the score of its whole state (log p(words) + acoustic, at its own
    hyperparameters) and how many tokens of each true word it holds whole."""
    out = []
    for k, ch in enumerate(seg.chains):
        segs = ch.path_seg.copy()
        segs[np.arange(segs.shape[1])[None, :] >= ch.path_len[:, None]] = 0      # padding -> a real segment
        total = score(seg, ch, (segs, seg.corpus.seg_word[segs], ch.path_len.copy()), rng, repeats)
        spelled = [seg.vocab.spell(int(ch.path_words[n, i])) for n in range(len(ch.path_len))
                   for i in range(ch.path_len[n])]
        out.append(dict(chain=k, score=total, whole_tokens={w: spelled.count(w) for w in targets}))
    return out


def run(experiment: int, seeds, overrides: dict, lists: int, repeats: int, words=None):
    simulate = simulate_experiment2 if experiment == 2 else simulate_experiment1
    targets = words or (LOCATION + (TABLE11_OBJECT_WORDS if experiment == 2 else ()))
    cfg = load_config(None, {f"segmentation.{k}": v for k, v in overrides.items()})
    rows = []
    for seed in seeds:
        scenes = simulate(3, seed)
        _, seg = segment_scenes(scenes, cfg, seed=seed, lists=lists)
        rng = np.random.default_rng(seed)
        seed_numba(seed)
        rows += score_segmenter(seg, targets, rng, repeats, seed)
    return rows


def run_cell(config: str, condition: str, trial: int, method: str = "rescam+o", n_candidates: int = 3,
             words=None, repeats: int = 20):
    """Rerun one grid cell (same seeds as the grid's row) and score the segmenter's chains as they
    stand after the last iteration's sweeps, the state the last K lists came from.  Returns
    (rows, per-chain totals, the Algorithm 1 result)."""
    cfg, spec, scenes, dseed, seed = cell_inputs(config, condition, method, n_candidates, trial)
    G, kept = cfg.iterative.iterations, {}

    def on_segmented(g, seg):
        if g == G:      # a copy: scoring re-seats customers, and the run goes on
            kept["seg"] = copy.deepcopy(seg)

    result = run_algorithm1(scenes, cfg, method, seed=seed, data_seed=dseed, on_segmented=on_segmented)
    targets = words or [c.word for c in spec.concepts] + list(spec.object_words or ())
    rng = np.random.default_rng(trial)
    seed_numba(trial)
    rows = score_segmenter(kept["seg"], targets, rng, repeats, trial)
    return rows, chain_totals(kept["seg"], targets, rng, repeats), result


def summary(rows) -> str:
    by = defaultdict(list)
    for r in rows:
        by[(r["word"], r["cut"])].append(r)
    out = ["| word | cut | chains | sites (mean) | whole now (mean) | whole > cut | mean log p(whole) - log p(cut) | "
           "whole > x | cut > x | estimate sd |", "|---|---|---|---|---|---|---|---|---|---|"]
    for (word, cut), rs in sorted(by.items()):
        d = np.array([r["whole_minus_cut"] for r in rs])
        out.append(f"| {word} | {cut} | {len(rs)} | {np.mean([r['sites'] for r in rs]):.1f} | "
                   f"{np.mean([r['whole_now'] for r in rs]):.1f} | {int(np.sum(d > 0))}/{len(rs)} | {d.mean():+.1f} | "
                   f"{sum(r['whole_minus_x'] > 0 for r in rs)}/{len(rs)} | {sum(r['cut_minus_x'] > 0 for r in rs)}/{len(rs)} | "
                   f"{np.sqrt(np.mean([r['x_again_minus_x'] ** 2 for r in rs]) / 2):.1f} |")
    return "\n".join(out)


def chain_table(totals, selected: int) -> str:
    """Markdown: per chain, its state's score and the true words' whole tokens (the selected list marked)."""
    words = list(totals[0]["whole_tokens"]) if totals else []
    out = ["| chain | log p(words) + acoustic | " + " | ".join(words) + " |", "|---|---|" + "---|" * len(words)]
    for t in totals:
        mark = " (selected)" if t["chain"] == selected else ""
        out.append(f"| {t['chain']}{mark} | {t['score']:.1f} | " + " | ".join(str(t["whole_tokens"][w]) for w in words) + " |")
    return "\n".join(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--experiment", type=int, choices=(1, 2), default=None, help="default 2; not with --cell")
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="default 900; not with --cell")
    ap.add_argument("--lists", type=int, default=None, help="segmenter chains per seed (default 4; not with --cell)")
    ap.add_argument("--repeats", type=int, default=20, help="random orders per score")
    ap.add_argument("--words", nargs="*", default=None, help="true words to test (default: all)")
    ap.add_argument("--set", action="append", type=setting, default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", default=None, help="write the rows as JSON lines here (with --cell also each "
                                                "chain's totals, to OUT.chains.jsonl)")
    ap.add_argument("--cell", default=None, metavar="CONFIG",
                    help="rerun a cell of this experiment config and score its last iteration instead")
    ap.add_argument("--condition", default="", help="with --cell: the condition")
    ap.add_argument("--trial", type=int, default=0, help="with --cell: the trial")
    ap.add_argument("--method", default="rescam+o", help="with --cell: the method")
    ap.add_argument("--candidates", type=int, default=3, help="with --cell: J")
    args = ap.parse_args(argv)
    overrides = dict(args.set)
    start = time.perf_counter()
    totals = None
    if args.cell:
        if overrides:
            ap.error("--set: not with --cell (the config's condition sets the segmenter)")
        for name in ("experiment", "seeds", "lists"):
            if getattr(args, name) is not None:
                ap.error(f"--{name}: not with --cell (the cell's config and seeds set it)")
        rows, totals, result = run_cell(args.cell, args.condition, args.trial, args.method, args.candidates,
                                        args.words, args.repeats)
        print(chain_table(totals, result.iterations[-1].selected))
        print()
    else:
        rows = run(args.experiment or 2, args.seeds or [900], overrides, args.lists or 4, args.repeats, args.words)
    print(summary(rows))
    print(f"\n{len(rows)} (seed, chain, word, cut) with sites; {time.perf_counter() - start:.0f} s")
    if args.out:
        with open(args.out, "w") as f:
            f.writelines(json.dumps(r) + "\n" for r in rows)
        if totals is not None:
            with open(f"{args.out}.chains.jsonl", "w") as f:
                f.writelines(json.dumps(t) + "\n" for t in totals)


if __name__ == "__main__":
    main()
