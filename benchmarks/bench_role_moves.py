"""What the role-exchange moves (inference/role_moves.py) cost a ReSCAM+O fit.

The fits of one Algorithm 1 iteration of ``--method rescam+o``: Experiment II scenes (seed 321),
their transcripts as K = 10 word lists (padded as Algorithm 1 pads them), 1 chain, Table 8's 50 + 100
sweeps, through the jitted driver ``fit.run_chains``, with ``inference.role_moves`` on and off. Each
setting is fitted once first (compilation, persistent cache), then ``--repeats`` timed fits of each,
alternating, so both see the same machine load. Prints a Markdown table of the medians and their
ratio, and the share of sweeps in which each move was accepted (mean over lists and draws).

    .venv/bin/python benchmarks/bench_role_moves.py [--repeats 5] [--candidates 3 20] [--out FILE]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _report import emit, run_line


def _setup(candidates: int, lists: int, role_moves: bool):
    from rescam.config import load_config
    from rescam.inference.iterative import _with_chains, padded_arrays
    from rescam.scenes.simulate import simulate_experiment2

    cfg = load_config(overrides={"inference": {"role_moves": role_moves}})
    cfg = _with_chains(cfg, 1)
    scenes = simulate_experiment2(candidates, seed=321)
    words = [sc.utterance.transcript.split() for sc in scenes.scenes]
    ids, mask, vocabs = padded_arrays([words] * lists, cfg)
    return scenes.to_arrays(), cfg, dict(words=ids, word_mask=mask, vocab_size=len(vocabs[0]))


def _acceptance(fit_result) -> list[float]:
    """Share of (list, draw) in which each move was accepted: the kernel's own flags of every
    sweep (``sample_stats`` ``move_accepted``, [chains, draws, lists, move])."""
    flags = np.asarray(fit_result.stats["move_accepted"], dtype=np.float64)
    return flags.reshape(-1, flags.shape[-1]).mean(0).tolist()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--candidates", type=int, nargs="+", default=[3, 20])
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    from rescam.inference.fit import fit

    rows = []
    for j in args.candidates:
        setups = {on: _setup(j, 10, on) for on in (True, False)}
        run = {on: (lambda on=on, s=0: fit(setups[on][0], setups[on][1], seed=s, driver="scan", model="rescam+o",
                                           **setups[on][2])) for on in setups}
        first = {on: run[on]() for on in run}           # compile / load once
        times = {on: [] for on in run}
        for r in range(args.repeats):
            for on in run:
                start = time.perf_counter()
                run[on](s=r + 1)
                times[on].append(time.perf_counter() - start)
        t_on, t_off = np.median(times[True]), np.median(times[False])
        acc = _acceptance(first[True])
        rows.append((j, t_off, t_on, t_on / t_off, acc))
        n_scenes = setups[True][0].x.shape[0]
        print(f"J = {j}: off {t_off:.3f} s, on {t_on:.3f} s", flush=True)
    lines = ["## ReSCAM+O fit with and without the role-exchange moves\n",
             run_line(f"Experiment II scenes (seed 321, {n_scenes} scenes), transcripts as 10 lists, "
                      f"1 chain, 50 + 100 sweeps, median of {args.repeats} fits each\n"),
             "| J | role_moves = false [s] | role_moves = true [s] | ratio | accepted: location-object, "
             "location-other, object-other |", "|---|---|---|---|---|"]
    lines += [f"| {j} | {a:.3f} | {b:.3f} | {r:.2f}x | {', '.join(f'{x:.3f}' for x in acc)} |"
              for j, a, b, r, acc in rows]
    emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
