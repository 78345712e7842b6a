"""Concept learning through ``numpyro.infer.MCMC`` vs the jitted driver ``fit.run_chains``.

Both run the same kernel with the same keys and give the same draws (tests/test_driver.py); the
driver is traced once per shape per process, while every ``MCMC.run`` lowers its sampling loop
again. Algorithm 1 makes 21 fits per trial, so the per-fit overhead is what this measures: the
fits of one trial's shapes (K = 10 lists or 1 list, 1 chain; Table 8's 50 + 100 sweeps) on
Experiment I scenes, after one warm-up fit of each (compilation, persistent cache), then
``--repeats`` timed fits of each driver, alternating. Prints a Markdown table with the ratio.

    .venv/bin/python benchmarks/bench_driver.py [--repeats 5] [--candidates 3] [--out FILE]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _report import emit, run_line


def _setup(candidates: int, lists: int):
    from rescam.config import load_config
    from rescam.inference.iterative import _with_chains, padded_arrays
    from rescam.scenes.simulate import simulate_experiment1

    cfg = _with_chains(load_config(), 1)
    scenes = simulate_experiment1(candidates, seed=123)
    words = [sc.utterance.transcript.split() for sc in scenes.scenes]
    ids, mask, vocabs = padded_arrays([words] * lists, cfg)
    return scenes.to_arrays(), cfg, dict(words=ids, word_mask=mask, vocab_size=len(vocabs[0]))


def _time(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    from rescam.inference.fit import fit

    rows = []
    for lists in (10, 1):
        arrays, cfg, kw = _setup(args.candidates, lists)
        runs = {d: (lambda d=d, s=0: fit(arrays, cfg, seed=s, driver=d, **kw)) for d in ("mcmc", "scan")}
        for d in runs:
            runs[d]()                                   # compile / load once
        times = {d: [] for d in runs}
        for r in range(args.repeats):
            for d in runs:
                times[d].append(_time(lambda d=d, r=r: fit(arrays, cfg, seed=r + 1, driver=d, **kw)))
        m, s = np.median(times["mcmc"]), np.median(times["scan"])
        rows.append((lists, m, s, m / s))
    lines = ["## Concept learning: MCMC.run vs run_chains (same draws)\n",
             run_line(f"J = {args.candidates}, 76 scenes, 50 + 100 sweeps, 1 chain, "
                      f"median of {args.repeats} fits each\n"),
             "| word lists | MCMC.run [s] | run_chains [s] | ratio |", "|---|---|---|---|"]
    lines += [f"| {k} | {m:.3f} | {s:.3f} | {r:.1f}x |" for k, m, s, r in rows]
    emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
