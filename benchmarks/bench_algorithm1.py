#!/usr/bin/env python
"""Where the time of an Algorithm 1 trial goes: seconds per trial per method and J, split into
recognition, segmentation, concept learning and MI + LM update (rescam.inference.iterative).

Run from the repository root::

    .venv/bin/python benchmarks/bench_algorithm1.py                      # one trial per method, J = 3 and 20
    .venv/bin/python benchmarks/bench_algorithm1.py --candidates 3 --methods rescam baseline
    .venv/bin/python benchmarks/bench_algorithm1.py --from-grid experiments/results/experiment1 [--last N]

The first form runs trials itself with the paper's settings (Table 8; ``--config`` to change),
trial index 0 and base seed 0, so each is the same trial as cell (method, J, 0) of
``configs/experiment1.toml``. A warm-up trial of every J runs first so that compilation into the
persistent JAX cache is not charged to the first method; compile time that remains (new shapes
reached later) is part of ``concept learning``. ``--from-grid`` summarises the rows of a grid run
instead (means over its trials) and adds the grid's measured wall time and compute seconds.
The table goes to stdout and to ``benchmarks/results/algorithm1.md`` (``--out`` overrides).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from rescam.config import config_to_toml, load_config
from rescam.inference.iterative import METHODS, PHASES
from rescam.trial import run_trial

from _report import emit, run_line

HEADER = ["method", "J", "trials", "seconds/trial"] + [f"{p} [s]" for p in PHASES] + ["other [s]"]


def _row(method: str, J: int, rows: list[dict]) -> list[str]:
    total = np.mean([r["seconds"] for r in rows])
    phases = [np.mean([r["phase_seconds"].get(p, 0.0) for r in rows]) for p in PHASES]
    return [method, str(J), str(len(rows)), f"{total:.1f}"] + [f"{x:.1f}" for x in phases] + \
        [f"{total - sum(phases):.1f}"]


def _markdown(rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def run_benchmark(methods, candidates, config) -> tuple[str, list[list[str]]]:
    cfg = load_config(config)
    table = []
    for J in candidates:
        print(f"warm-up trial at J={J} (compiles into the persistent cache)", file=sys.stderr)
        run_trial("rescam" if "rescam" in methods else methods[0], J, 99, 0, cfg)
        for m in methods:
            start = time.perf_counter()
            row = run_trial(m, J, 0, 0, cfg)
            print(f"{m} J={J}: {time.perf_counter() - start:.1f} s", file=sys.stderr)
            table.append(_row(m, J, [row]))
    note = f"Trial 0 of each cell, base seed 0; config:\n\n```toml\n{config_to_toml(cfg)}```\n"
    return note, table


def from_grid(directory: Path, last: int | None = None) -> tuple[str, list[list[str]]]:
    rows = [json.loads(line) for line in (directory / "trials.jsonl").read_text().splitlines()
            if line.strip().endswith("}")]
    total = len(rows)
    if last:                        # e.g. only the rows computed since a change of the code
        rows = rows[-last:]
    table = []
    for m in METHODS:
        for J in sorted({r["n_candidates"] for r in rows}):
            cell = [r for r in rows if r["method"] == m and r["n_candidates"] == J]
            if cell:
                table.append(_row(m, J, cell))
    compute = sum(r["seconds"] for r in rows)
    note = f"Grid `{directory}`: {len(rows)} finished trials{f' (the last {last} of {total})' if last else ''}, " \
           f"{compute / 3600:.2f} h of trial compute"
    progress = directory / "progress.json"
    if progress.exists():
        p = json.loads(progress.read_text())
        note += f"; progress.json: {json.dumps(p)}"
    return note + ".\n", table


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--methods", nargs="+", default=[m for m in METHODS], choices=list(METHODS))
    ap.add_argument("--candidates", nargs="+", type=int, default=[3, 20])
    ap.add_argument("--config", type=Path, default=None)
    ap.add_argument("--from-grid", type=Path, default=None)
    ap.add_argument("--last", type=int, default=None, help="with --from-grid: only the last N rows")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/algorithm1.md"))
    args = ap.parse_args(argv)
    note, table = (from_grid(args.from_grid, args.last) if args.from_grid
                   else run_benchmark(args.methods, args.candidates, args.config))
    text = (f"## Algorithm 1: seconds per trial by phase\n\n{run_line()}\n\n{note}\n{_markdown(table)}\n\n"
            "`other`: scene simulation, point estimates, metrics and diagnostics of the final fit.\n")
    emit(text, args.out)


if __name__ == "__main__":
    main()
