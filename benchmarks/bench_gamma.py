"""Gamma draws: ``jax.random.gamma`` (the baseline) vs our vectorised ``inference.gamma.log_gamma``.

The shapes are those of one ReSCAM sweep over K lists (S x V + V + 1 per list: phi, psi, lam of
eqs. 3-4, 11-12), mostly beta = 0.1 with a few counts, jitted and vmapped over the lists as the
kernel does. Both are timed in the same process, alternating, after one compiling call each;
prints a Markdown table with the ratio.

    .venv/bin/python benchmarks/bench_gamma.py [--lists 10] [--vocab 128] [--repeats 20] [--out FILE]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _report import emit, run_line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lists", type=int, default=10)
    ap.add_argument("--vocab", type=int, default=128)
    ap.add_argument("--concepts", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()

    import jax
    import jax.numpy as jnp

    from rescam.inference.gamma import log_gamma

    rng = np.random.default_rng(0)
    n = args.concepts * args.vocab + args.vocab + 1
    counts = rng.poisson(0.05, (args.lists, n)) * rng.integers(1, 20, (args.lists, n))
    shapes = jnp.asarray(0.1 + counts, jnp.float32)
    fns = {"jax.random.gamma": jax.jit(jax.vmap(jax.random.gamma)),
           "log_gamma (ours)": jax.jit(jax.vmap(lambda k, a: jnp.exp(log_gamma(k, a))))}
    keys = jax.random.split(jax.random.PRNGKey(0), args.lists)
    for f in fns.values():
        f(keys, shapes).block_until_ready()
    times = {name: [] for name in fns}
    for r in range(args.repeats):
        keys = jax.random.split(jax.random.PRNGKey(r + 1), args.lists)
        for name, f in fns.items():
            start = time.perf_counter()
            f(keys, shapes).block_until_ready()
            times[name].append(time.perf_counter() - start)
    base = np.median(times["jax.random.gamma"])
    lines = [
        "## Gamma draws of one sweep: jax.random.gamma vs inference/gamma.py",
        "",
        run_line(f"{args.lists} lists x {n} shapes; median of {args.repeats}"),
        "",
        "| sampler | ms per sweep's draws | ratio to jax.random.gamma |",
        "|---|---|---|",
    ]
    for name, t in times.items():
        lines.append(f"| {name} | {np.median(t) * 1e3:.2f} | {np.median(t) / base:.3f} |")
    emit("\n".join(lines) + "\n", args.out)


if __name__ == "__main__":
    main()
