#!/usr/bin/env python
"""Benchmarks of the lattice word segmenter (``rescam.lexicon.segmenter``).

Run from the repository root::

    .venv/bin/python benchmarks/bench_segment.py            # full run
    .venv/bin/python benchmarks/bench_segment.py --quick    # smoke test (small sizes)

Prints Markdown tables and writes them to ``benchmarks/results/segment.md`` (``--quick``:
``segment-quick.md``; ``--out`` overrides).

Pipeline of every corpus: true phonemes of the Experiment I transcripts
(``simulate_experiment1(4, seed)``; several seeds concatenated for 760 utterances) ->
``SimulatedRecognizer(per, density)`` phoneme lattices -> ``recognize_corpus`` with a
``UniformLM`` over ``syllable_lexicon()`` -> the word lattice of each -> ``word_to_syllable_lattice``
-> the segmenter, whose units are the syllable labels of ``syllable_lexicon()`` (exactly the labels
``word_to_syllable_lattice`` emits; checked).

Parts:

(a) Speed on the 76-utterance corpus (PER 0.2, density 1.5): seconds per sweep of the compiled
    sampler (one chain) and of the pure-Python reference (``segmenter_reference``), both from a
    cold start with ``resample_hyper=False`` and the same seed, so they run the *same* chain
    (the table says whether the per-sweep log Z agree), and their ratio.
(b) Scaling: 76 and 760 utterances x lattice density 1.0, 1.5, 2.5: segments, lattice building
    time, compiled seconds per sweep (default settings, one chain).
(c) Quality at PER 0, 0.1, 0.2, 0.3 (density 1.5): K lists (chains, default settings incl.
    hyperparameter resampling) after S sweeps; boundary F and token F against the true
    segmentation (alignment rule: ``rescam.evaluation.segmentation``), mean and range over the
    lists; for mae / ushiro / migi / hidari the number of lists whose lexicon has an entry with
    PAR >= 0.8, and the mean best PAR.
(d) Warm start after re-recognition with a word 3-gram.
(e) The spelling-model memo of ``ffbs.unigram_probs`` against G0 computed per segment
    (``ffbs.forward``), on the same state in the same run (``--parts e``).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from rescam.evaluation.segmentation import par_coverage, segmentation_scores
from rescam.lexicon.ngram import UniformLM
from rescam.lexicon.phonemes import romaji_to_phonemes
from rescam.lexicon.recognition import Lexicon, recognize_corpus, syllable_lexicon, word_to_syllable_lattice
from rescam.lexicon.recognizer import SimulatedRecognizer, corpus_phonemes
from rescam.lexicon.segmenter import Segmenter, SegmenterSettings
from rescam.lexicon.segmenter_reference import ReferenceSegmenter
from rescam.scenes import simulate_experiment1

from _report import markdown_table as table

LOCATION_WORDS = ("mae", "ushiro", "migi", "hidari")
SCENE_SEEDS = tuple(range(10))       # corpus copy i uses simulate_experiment1(4, seed=i)
RECOGNIZER_SEED = 0
SEGMENTER_SEED = 0


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def corpus(n_copies: int):
    """(names, true phonemes, true words as phoneme tuples) of n_copies x 76 utterances."""
    names, phons, words = [], [], []
    for seed in SCENE_SEEDS[:n_copies]:
        ss = simulate_experiment1(4, seed=seed)
        nm, ph = corpus_phonemes(ss)
        names += [f"{x}_s{seed}" for x in nm]
        phons += ph
        words += [[romaji_to_phonemes(w) for w in sc.utterance.transcript.split()] for sc in ss.scenes]
    return names, phons, words


_LEX = syllable_lexicon()
_LEXICON = Lexicon(_LEX)
_LM = UniformLM(list(_LEX))
UNITS = tuple(_LEX)


def syllable_lattices(names, phons, per, density):
    lats = SimulatedRecognizer(per=per, density=density).recognize_corpus(phons, names, seed=RECOGNIZER_SEED)
    recs = recognize_corpus(lats, _LEXICON, _LM, n_best=1)
    syl = [word_to_syllable_lattice(r.word_lattice, _LEXICON) for r in recs]
    labels = {lab for lat in syl for lab in lat.labels}
    missing = labels - set(UNITS)
    if missing:
        raise RuntimeError(f"syllable lattices use labels outside the unit inventory: {sorted(missing)[:5]}")
    return syl


def _jit_warmup():
    seg = Segmenter(("a", "b"), SegmenterSettings(sweeps=1), n_chains=1, seed=0)
    seg.set_text([("a", "b", "a")])
    seg.run(1)


def part_a(args) -> str:
    names, phons, _ = corpus(1)
    syl = syllable_lattices(names, phons, 0.2, 1.5)
    s = SegmenterSettings(resample_hyper=False, type_moves=0)   # the reference has neither
    _jit_warmup()
    nb = Segmenter(UNITS, s, n_chains=1, seed=SEGMENTER_SEED)
    nb.set_corpus(syl)
    k = args.ref_sweeps
    t0 = time.perf_counter()
    z_nb = nb.run(k)[0]
    t_nb = (time.perf_counter() - t0) / k
    log(f"(a) compiled: {t_nb:.3f} s/sweep over {k} sweeps")
    ref = ReferenceSegmenter(UNITS, s, seed=SEGMENTER_SEED)
    ref.set_corpus(syl)
    t0 = time.perf_counter()
    z_ref = ref.run(k)[0]
    t_ref = (time.perf_counter() - t0) / k
    log(f"(a) reference: {t_ref:.3f} s/sweep over {k} sweeps")
    same = bool(np.allclose(z_nb, z_ref, rtol=1e-12)) and nb.lists().words[0] == ref.lists().words[0]
    # more compiled sweeps for a steadier number (the state after k sweeps is the reference's)
    t0 = time.perf_counter()
    nb.run(args.numba_sweeps)
    t_nb_long = (time.perf_counter() - t0) / args.numba_sweeps
    c = nb.corpus
    rows = [["compiled (Numba)", f"{t_nb:.3f}", f"{t_nb_long:.3f}", "1"],
            ["pure-Python reference", f"{t_ref:.2f}", "-", f"{t_ref / t_nb:.0f}x"]]
    return (f"### (a) Sweep time, 76 utterances, PER 0.2, density 1.5 ({c.seg_word.size} segments, "
            f"{int(c.n_nodes.sum())} nodes)\n\n"
            + table(["sampler", f"s/sweep (sweeps 1-{k}, cold)", f"s/sweep (next {args.numba_sweeps})",
                     "slower by"], rows)
            + f"\n\nSame chain (per-sweep log Z equal to 1e-12 and identical lists after {k} sweeps): "
              f"**{'yes' if same else 'NO'}**.\n")


def part_b(args) -> str:
    rows = []
    for copies in args.copies:
        names, phons, _ = corpus(copies)
        for density in args.densities:
            t0 = time.perf_counter()
            syl = syllable_lattices(names, phons, 0.2, density)
            t_lat = time.perf_counter() - t0
            seg = Segmenter(UNITS, SegmenterSettings(), n_chains=1, seed=SEGMENTER_SEED)
            t0 = time.perf_counter()
            seg.set_corpus(syl)
            t_seg = time.perf_counter() - t0
            seg.run(1)                              # first sweep: no words to remove yet
            t0 = time.perf_counter()
            seg.run(args.scale_sweeps)
            t_sw = (time.perf_counter() - t0) / args.scale_sweeps
            c = seg.corpus
            rows.append([len(names), density, c.seg_word.size, f"{c.seg_word.size / len(names):.0f}",
                         c.max_in_degree(), f"{t_lat:.1f}", f"{t_seg:.1f}", f"{t_sw:.3f}",
                         f"{t_sw / len(names) * 1e3:.2f}"])
            log(f"(b) N={len(names)} density={density}: {t_sw:.3f} s/sweep")
    return ("### (b) Scaling (PER 0.2, compiled, 1 chain, default settings)\n\n"
            + table(["utterances", "density", "segments", "segments/utt", "max in-degree",
                     "recognition+syllable lattices (s)", "segment arrays (s)",
                     f"s/sweep (mean of {args.scale_sweeps})", "ms/utterance/sweep"], rows) + "\n")


def _hyp_phonemes(seg: Segmenter, ch, n):
    v = seg.vocab
    return [tuple(p for u in v.words[int(w)] for p in romaji_to_phonemes(v.units[u]))
            for w in ch.path_words[n, :ch.path_len[n]]]


def part_c(args) -> str:
    names, phons, true_words = corpus(1)
    rows = []
    for per in args.pers:
        syl = syllable_lattices(names, phons, per, 1.5)
        seg = Segmenter(UNITS, SegmenterSettings(sweeps=args.quality_sweeps), n_chains=args.lists,
                        seed=SEGMENTER_SEED)
        seg.set_corpus(syl)
        t0 = time.perf_counter()
        seg.run()
        t_run = time.perf_counter() - t0
        bf, tf = [], []
        for ch in seg.chains:
            hyp = [_hyp_phonemes(seg, ch, n) for n in range(len(names))]
            sc = segmentation_scores(hyp, true_words)
            bf.append(sc.boundary_f)
            tf.append(sc.token_f)
        lists = seg.lists()
        lexicons = [lists.lexicon(k) for k in range(args.lists)]
        cov = par_coverage(LOCATION_WORDS, lexicons)
        row = [per, f"{np.mean(bf):.3f} [{min(bf):.3f}, {max(bf):.3f}]",
               f"{np.mean(tf):.3f} [{min(tf):.3f}, {max(tf):.3f}]",
               f"{np.mean([len(x) for x in lexicons]):.0f}"]
        row += [f"{cov[w]['n_lists']}/{args.lists} ({np.mean(cov[w]['best_par']):.2f})" for w in LOCATION_WORDS]
        rows.append(row)
        log(f"(c) PER {per}: boundary F {np.mean(bf):.3f}, token F {np.mean(tf):.3f} ({t_run:.0f} s)")
    return (f"### (c) Segmentation quality (76 utterances, density 1.5, {args.lists} lists = chains, "
            f"{args.quality_sweeps} sweeps, default settings)\n\n"
            "Boundary / token F: mean [min, max] over the lists. Location words: lists with an entry "
            "of PAR >= 0.8 (mean best PAR over the lists).\n\n"
            + table(["PER", "boundary F", "token F", "lexicon size"] + list(LOCATION_WORDS), rows) + "\n")


def _coverage(seg) -> str:
    lists = seg.lists()
    cov = par_coverage(LOCATION_WORDS, [lists.lexicon(k) for k in range(len(lists.words))])
    return " ".join(f"{cov[w]['n_lists']}" for w in LOCATION_WORDS)


def part_d(args) -> str:
    """Warm start: after a cold run, the utterances are recognised again with a word 3-gram built
    from list 0 (what Algorithm 1 does next), and every chain continues from its state."""
    from rescam.lexicon.ngram import KneserNeyLM
    from rescam.lexicon.recognition import build_lexicon

    names, phons, _ = corpus(1)
    lats = SimulatedRecognizer(per=0.2, density=1.5).recognize_corpus(phons, names, seed=RECOGNIZER_SEED)
    syl = [word_to_syllable_lattice(r.word_lattice, _LEXICON)
           for r in recognize_corpus(lats, _LEXICON, _LM, n_best=1)]
    seg = Segmenter(UNITS, SegmenterSettings(sweeps=args.quality_sweeps), n_chains=args.lists, seed=SEGMENTER_SEED)
    seg.set_corpus(syl)
    seg.run()
    words = seg.lists().words[0]
    lex_dict = build_lexicon(sorted({w for u in words for w in u}))
    lexicon = Lexicon(lex_dict)
    lm = KneserNeyLM.fit(words, order=3, vocab=tuple(lex_dict))
    syl2 = [word_to_syllable_lattice(r.word_lattice, lexicon) for r in recognize_corpus(lats, lexicon, lm, n_best=1)]
    cold = Segmenter(UNITS, SegmenterSettings(sweeps=args.quality_sweeps), n_chains=args.lists,
                     seed=SEGMENTER_SEED + 1)
    cold.set_corpus(syl2)
    seg.set_corpus(syl2)
    rows, done, zw, zc = [], 0, [], []
    for cp in (1, 2, 5, 10, 20, 40):
        zw.append(seg.run(cp - done))
        zc.append(cold.run(cp - done))
        done = cp
        rows.append([cp, f"{np.mean(zw[-1][:, -1]):.1f}", f"{np.mean(zc[-1][:, -1]):.1f}",
                     _coverage(seg), _coverage(cold)])
        log(f"(d) {cp} sweeps after set_corpus")
    z = np.concatenate(zw, axis=1).mean(axis=0)
    tail = z[-10:]
    within = next(i + 1 for i in range(len(z)) if abs(z[i] - tail.mean()) <= 2 * tail.std() + 1.0)
    return (f"### (d) Warm start (76 utterances, PER 0.2, {args.lists} chains)\n\n"
            "After a cold run of the default sweeps, the utterances are recognised again with a word "
            "3-gram fitted to list 0 (Algorithm 1's next step). Warm chains continue from their state; cold "
            "chains start afresh on the same new lattices. log Z: the summed log Z of the sweep, mean over "
            "chains. Location words: lists with an entry of PAR >= 0.8 for mae ushiro migi hidari.\n\n"
            + table(["sweeps after set_corpus", "warm log Z", "cold log Z", "warm: words", "cold: words"], rows)
            + f"\n\nThe warm chains' log Z is within noise of its level over sweeps 31-40 (2 sd + 1 nat) "
              f"after **{within}** sweep(s).\n")


def part_e(args) -> str:
    """The spelling-model memo of ``ffbs.unigram_probs``: forward passes over the 76 utterances
    with G0 computed per segment (``ffbs.forward``, the baseline) and memoised per unit pair
    (``unigram_probs`` + ``forward_given_p1``, what a sweep runs), on one state, in one run."""
    from rescam.lexicon import ffbs

    names, phons, _ = corpus(1)
    syl = syllable_lattices(names, phons, 0.2, 1.5)
    seg = Segmenter(UNITS, SegmenterSettings(), n_chains=1, seed=SEGMENTER_SEED)
    seg.set_corpus(syl)
    seg.run(args.memo_warm)
    st, c = seg.chains[0].state, seg.corpus
    memo = ffbs.unit_memo(st)
    alpha, p1 = np.empty(c.max_segments()), np.empty(c.max_segments())
    alpha2, p2 = np.empty(c.max_segments()), np.empty(c.max_segments())

    def utt(n):
        s0, s1, v0, v1 = c.seg_off[n], c.seg_off[n + 1], c.node_off[n], c.node_off[n + 1]
        return (int(c.n_nodes[n]), c.seg_word[s0:s1], c.seg_ac[s0:s1], c.out_ptr[v0 + n:v1 + n + 1],
                c.in_ptr[v0 + n:v1 + n + 1], c.in_idx[s0:s1], s1 - s0, c.seg_start[s0:s1])

    parts = [utt(n) for n in range(c.n_utterances)]

    def per_segment():
        return [ffbs.forward(st, nn, ss, w, ac, op, ip, ii, 1.0, alpha[:m], p1[:m])
                for nn, w, ac, op, ip, ii, m, ss in parts]

    def memoised():
        out = []
        for nn, w, ac, op, ip, ii, m, _ in parts:
            ffbs.unigram_probs(st, w, p2[:m], *memo)
            out.append(ffbs.forward_given_p1(st, nn, w, ac, op, ip, ii, 1.0, alpha2[:m], p2[:m]))
        return out

    same = per_segment() == memoised()
    times = {}
    for name, fn in (("per segment (ffbs.forward)", per_segment), ("memoised (unigram_probs)", memoised)):
        reps = []
        for _ in range(args.memo_reps):
            t0 = time.perf_counter()
            fn()
            reps.append(time.perf_counter() - t0)
        times[name] = float(np.median(reps))
    base = times["per segment (ffbs.forward)"]
    rows = [[k, f"{1000 * v:.2f}", f"{v / base:.2f}"] for k, v in times.items()]
    return (f"### (e) Spelling-model memo (76 utterances, PER 0.2, density 1.5, state after {args.memo_warm} "
            f"sweeps)\n\nForward passes over every utterance, median of {args.memo_reps} in one run.\n\n"
            + table(["G0 of each segment's word", "ms per pass over the corpus", "ratio"], rows)
            + f"\n\nSame log Z for every utterance, bit for bit: **{'yes' if same else 'NO'}**.\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke test)")
    ap.add_argument("--parts", default="a,b,c,d,e")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.quick:
        args.ref_sweeps, args.numba_sweeps = 1, 3
        args.copies, args.densities, args.scale_sweeps = (1,), (1.0, 2.5), 2
        args.pers, args.lists, args.quality_sweeps = (0.0, 0.2), 3, 5
        args.memo_warm, args.memo_reps = 2, 3
    else:
        args.ref_sweeps, args.numba_sweeps = 2, 10
        args.copies, args.densities, args.scale_sweeps = (1, 10), (1.0, 1.5, 2.5), 3
        args.pers, args.lists, args.quality_sweeps = (0.0, 0.1, 0.2, 0.3), 10, 100
        args.memo_warm, args.memo_reps = 20, 21
    out = args.out or Path(__file__).parent / "results" / ("segment-quick.md" if args.quick else "segment.md")
    parts = [p.strip() for p in args.parts.split(",")]
    head = (f"## Lattice word segmentation benchmark{' (--quick)' if args.quick else ''}\n\n"
            f"{datetime.datetime.now().isoformat(timespec='seconds')}; {platform.node()}, "
            f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
            f"{platform.python_version()}, numpy {np.__version__}, numba "
            f"{__import__('numba').__version__}; single-threaded sampler.\n"
            f"Seeds: scenes simulate_experiment1(4, seed) with seed in {list(SCENE_SEEDS[:max(args.copies)])}, "
            f"recognizer seed {RECOGNIZER_SEED}, segmenter seed {SEGMENTER_SEED}.\n")
    sections = [head]
    print(head, flush=True)
    for p, fn in (("a", part_a), ("b", part_b), ("c", part_c), ("d", part_d), ("e", part_e)):
        if p in parts:
            log(f"part ({p}) ...")
            sec = fn(args)
            print(sec, flush=True)
            sections.append(sec)
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text("\n".join(sections))
    log(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
