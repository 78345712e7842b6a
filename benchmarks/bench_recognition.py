#!/usr/bin/env python
"""Algorithm 1's step (i) outside the segmenter's sweeps, at this source tree against another
commit's, timed in the same run: recognition of every utterance's phoneme lattice, the beam
pruning of the word lattices, their conversion to syllable lattices, and the segment arrays
the segmenter builds from them (``set_corpus``).

Run from the repository root::

    .venv/bin/python benchmarks/bench_recognition.py            # ~3 min on 2 cores
    .venv/bin/python benchmarks/bench_recognition.py --ref HEAD~3

The baseline is the tree of ``--ref`` (default :data:`BASELINE`, the commit before the speed-ups
of ``lexicon/lattice.py``, ``recognition.py`` and ``segments.py``), unpacked with ``git archive``
into a temporary folder; each tree runs in its own Python process (``PYTHONPATH`` puts that tree's
``rescam`` first), the two alternating ``--repeats`` times; the table has the best time of each.
Both work on the same data: Experiment I's scenes at J = 3 (``simulate_experiment1(3, seed=5)``),
the simulated recognizer's lattices of data seed 5, recognised once with the initial LM (the
syllables at uniform probability, iteration 1) and once with a class 3-gram of the true
transcripts, location words in one class (what a later iteration's LM looks like). The pruning,
syllable-lattice and segment rows add up both passes.

Each process also prints a digest of what it computed (the syllable lattices' arcs and scores,
the segment arrays, the final 1-best words), and the script says whether the digests agree:
a speed-up that changed a number would change what the segmenter and the concept learning see.

Prints a Markdown table and writes it to ``benchmarks/results/recognition.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import emit, markdown_table, run_line  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
BASELINE = "d779add"    # experiment2_block_beam_sweeps' config: the last commit before the speed-ups
STEPS = ("recognition, uniform LM", "recognition, class 3-gram", "beam pruning", "to syllable lattices",
         "segment arrays (max_paths 24)", "segment arrays (max_paths 96)", "final recognition (1-best)")


def _digest(h, *arrays) -> None:
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())


def _worker() -> dict:
    """Time each step once on this process's ``rescam``; return seconds and the digest."""
    from rescam.config import RescamConfig
    from rescam.inference.iterative import get_method, recognize_lattices, recognize_words, update_lm
    from rescam.lexicon.pipeline import phoneme_lattices, syllable_units
    from rescam.lexicon.recognition import word_to_syllable_lattice
    from rescam.lexicon.segments import Vocabulary, corpus_segments
    from rescam.scenes import simulate_experiment1

    cfg = RescamConfig()
    scenes = simulate_experiment1(3, seed=5)
    phon = phoneme_lattices(scenes, cfg, seed=5)
    truth = [sc.utterance.transcript.split() for sc in scenes.scenes]
    loc = [sc.truth.location_word for sc in scenes.scenes]
    lm, words = update_lm(truth, loc, cfg, get_method("rescam"))
    seconds, h = {}, hashlib.sha256()

    def timed(step, fn):
        start = time.perf_counter()
        out = fn()
        seconds[step] = seconds.get(step, 0.0) + time.perf_counter() - start
        return out

    beam = cfg.iterative.lattice_beam          # pruned below as its own step, so unpruned here
    cfg_nobeam = cfg.model_copy(update={"iterative": cfg.iterative.model_copy(update={"lattice_beam": float("inf")})})
    for step, (model, lex_words) in zip(STEPS[:2], [(None, ()), (lm, words)]):
        lexicon, recs = timed(step, lambda: recognize_lattices(phon, cfg_nobeam, model, lex_words))
        r = cfg.recognition
        recs = timed(STEPS[2], lambda: [x.word_lattice.prune(beam=beam, acoustic_scale=r.acoustic_scale,
                                                               lm_scale=r.lm_scale) for x in recs])
        syl = timed(STEPS[3], lambda: [word_to_syllable_lattice(x, lexicon) for x in recs])
        for lat in syl:
            _digest(h, lat.src, lat.dst, lat.ac, lat.lm)
            h.update("|".join(lat.labels).encode())
        for step_seg, paths in zip(STEPS[4:6], (24, 96)):
            vocab = Vocabulary(syllable_units())
            seg = timed(step_seg, lambda: corpus_segments(syl, vocab, max_units=cfg.segmentation.max_units,
                                                          max_paths=paths))
            _digest(h, seg.seg_start, seg.seg_end, seg.seg_word, seg.seg_ac)
    final = timed(STEPS[6], lambda: recognize_words(phon, cfg, lm, words))
    h.update(json.dumps(final).encode())
    return {"seconds": seconds, "digest": h.hexdigest()[:16]}


def _tree(ref: str, into: Path) -> Path:
    """``git archive`` of ``ref`` laid out as an importable ``rescam`` package under ``into``: each
    top-level folder linked where that tree's own ``pyproject.toml`` maps it (``package-dir``)."""
    src = into / "src"
    archive = subprocess.run(["git", "-C", str(REPO), "archive", ref], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as t:
        t.extractall(src, filter="data")
    package_dir = tomllib.loads((src / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    pkg = into / "pkg"
    pkg.mkdir()
    for name, folder in sorted(package_dir.items()):     # "rescam" before "rescam.models", ...
        (pkg / name.replace(".", "/")).symlink_to(src / folder, target_is_directory=True)
    return pkg


def _run(path: Path | None) -> dict:
    env = dict(os.environ)
    if path is not None:
        env["PYTHONPATH"] = str(path)
    out = subprocess.run([sys.executable, __file__, "--worker"], env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ref", default=BASELINE, help="commit of the baseline tree (default: %(default)s)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", type=Path, default=REPO / "benchmarks/results/recognition.md")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        print(json.dumps(_worker()))
        return
    ref = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short=12", args.ref], check=True,
                         capture_output=True, text=True).stdout.strip()
    best = {"baseline": {}, "current": {}}
    digests = {"baseline": set(), "current": set()}
    with tempfile.TemporaryDirectory() as tmp:
        base = _tree(ref, Path(tmp))
        for i in range(args.repeats):
            for name, path in (("baseline", base), ("current", None)):
                got = _run(path)
                digests[name].add(got["digest"])
                for step, s in got["seconds"].items():
                    best[name][step] = min(best[name].get(step, np.inf), s)
                print(f"repeat {i + 1}/{args.repeats}, {name}: {sum(got['seconds'].values()):.2f} s", file=sys.stderr)
    rows = [[step, f"{best['baseline'][step]:.3f}", f"{best['current'][step]:.3f}",
             f"{best['baseline'][step] / best['current'][step]:.2f}x"] for step in STEPS]
    tb, tc = sum(best["baseline"].values()), sum(best["current"].values())
    rows.append(["all of the above", f"{tb:.3f}", f"{tc:.3f}", f"{tb / tc:.2f}x"])
    same = digests["baseline"] == digests["current"] and len(digests["current"]) == 1
    text = "\n".join([
        "# Step (i) outside the sweeps: this tree against a baseline commit", "",
        run_line(), "",
        f"Command: `.venv/bin/python benchmarks/bench_recognition.py --ref {args.ref} --repeats {args.repeats}`. "
        f"Baseline: the tree of {ref}. Best of {args.repeats} alternating runs; 76 utterances (Experiment I, J = 3).", "",
        markdown_table(["step", "baseline [s]", "this tree [s]", "speed-up"], rows), "",
        f"Same lattices, segments and 1-best words in both trees: **{'yes' if same else 'NO'}** "
        f"(digests {sorted(digests['baseline'])} / {sorted(digests['current'])}).", ""])
    emit(text, args.out)


if __name__ == "__main__":
    main()
