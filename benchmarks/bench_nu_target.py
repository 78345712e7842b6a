#!/usr/bin/env python
"""The collapsed target of the nu move (``conditionals.concept_angle_loglik``): cos(theta - a) as
a product of precomputable cosines and sines against the direct cosine of the difference.

Run from the repository root::

    .venv/bin/python benchmarks/bench_nu_target.py          # ~4 min on 2 shared cores

The nu move (``nu_collapsed_mh``) scores a 36-cell grid of angles for every concept, M x N x J
cosines per sweep (36 x 76 x 20 at J = 20). Since 2026-12-18 the target takes
cos(theta - a) = cos theta cos a + sin theta sin a; the *difference* form it replaced is
patched back in for the baseline, measured in the same run: a whole ReSCAM fit of Algorithm 1
(10 word lists, 1 chain, Table 8's 50 + 100 sweeps, Experiment I scenes
``simulate_experiment1(J, seed=3)``, the noisy lists of ``bench_word_marginal._lists``), seconds
per fit after a warm-up fit of the same shape, best of 3, and whether both forms give the same
discrete draws (same key; float32 rounding differs by ~1e-7, so a draw can part).

Prints a Markdown table and writes it to ``benchmarks/results/nu_target.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import i0e, logsumexp

from rescam.config import load_config
from rescam.inference import conditionals as cond
from rescam.inference.iterative import padded_arrays
from rescam.jaxsetup import configure_jax
from rescam.machine import machine_info, machine_label
from rescam.scenes import simulate_experiment1

from _report import emit, markdown_table  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_word_marginal import _lists, best_fit  # noqa: E402


def difference_form(data, rest, c, kappa, angles):
    """``concept_angle_loglik`` before 2026-12-18: the cosine of each difference."""
    a_n, k_n = angles[:, c], kappa[c]
    log_norm = cond.LOG_2PI + jnp.log(i0e(k_n))
    cos_term = k_n[:, None] * (jnp.cos(data.angle - a_n[..., None]) - 1.0)
    per_scene = logsumexp(rest + cos_term, axis=-1) - log_norm
    return per_scene @ jax.nn.one_hot(c, angles.shape[1], dtype=per_scene.dtype)


def time_fit(form, arrays, cfg, ids, mask, vocabs, repeats: int):
    original = cond.concept_angle_loglik
    cond.concept_angle_loglik = form
    try:
        return best_fit(arrays, cfg, ids, mask, vocabs, repeats, "rescam")
    finally:
        cond.concept_angle_loglik = original


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--candidates", type=int, nargs="+", default=[3, 20])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/nu_target.md"))
    args = p.parse_args(argv)
    configure_jax()
    cfg = load_config()
    rows = []
    for j in args.candidates:
        ss = simulate_experiment1(j, seed=3)
        ids, mask, vocabs = padded_arrays(_lists(ss, 0.25, np.random.default_rng(0)), cfg)
        data = (ss.to_arrays(), cfg, ids, mask, vocabs, args.repeats)
        old, f_old = time_fit(difference_form, *data)
        new, f_new = time_fit(cond.concept_angle_loglik, *data)
        same = all(np.array_equal(f_old.samples[k], f_new.samples[k]) for k in ("C", "pi", "z"))
        rows.append([f"ReSCAM fit, J = {j}, 10 lists, T = {ids.shape[2]}", f"{old:.2f}", f"{new:.2f}",
                     f"{old / new:.2f}", "same discrete draws" if same else "draws part (float rounding)"])
    head = ["what", "difference form [s]", "product form [s]", "ratio", "check"]
    text = (f"# The nu move's target: cos(theta - a) as products vs differences ({time.strftime('%Y-%m-%d %H:%M')})\n\n"
            f"Machine: {machine_label(machine_info())}.\n\n"
            f"Command: `.venv/bin/python benchmarks/bench_nu_target.py`. Best of {args.repeats}; seconds of wall "
            "time (other work may share the cores, so only the ratio counts).\n\n" + markdown_table(head, rows) + "\n")
    emit(text, args.out)


if __name__ == "__main__":
    main()
