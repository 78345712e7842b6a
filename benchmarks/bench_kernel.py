#!/usr/bin/env python
"""Speed benchmarks of the ReSCAM Gibbs/MH kernel (``rescam.inference.kernel.ReSCAMGibbs``).

Run from the repository root::

    .venv/bin/python benchmarks/bench_kernel.py            # full run (~17-20 min on 2 shared cores)
    .venv/bin/python benchmarks/bench_kernel.py --quick    # smoke test (small sizes, ~2 min)

It prints Markdown tables and writes them to ``benchmarks/results/kernel.md`` (``--quick``:
``benchmarks/results/kernel-quick.md``; ``--out`` overrides). See ``benchmarks/README.md`` for the
meaning of every column.

Parts (``--parts 1,2,3`` selects):

1. The custom kernel on Experiment I scenes (N=76, S_max=10), J in {3, 5, 10, 15, 20}, L=10 word
   lists x 4 chains vectorised in one compiled call: compile (cold cache), warm-cache run, time per
   sweep, bulk ESS and R-hat of mu and lam, for Table 8's settings (50/100) and a long run.
2. The same data (one word list): custom kernel vs NumPyro's ``HMCGibbs(NUTS)`` (our discrete
   conditionals as ``gibbs_fn``) and ``DiscreteHMCGibbs(NUTS)``, ms per effective sample.
3. Scaling in N (76, 760, 7600 scenes) for J=3 and J=20: time per sweep, 1 and 10 lists x 4 chains.

Timing: every "exec" time is wall time minus the time JAX spent tracing, lowering and compiling
(including persistent-cache look-ups) inside the timed region, measured from JAX's own monitoring
events (``/jax/core/compile/*`` time spans). The JAX persistent cache points at a fresh temporary
folder (``RESCAM_JAX_CACHE``), so the first run of each shape is a cold compile.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shutil
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

warnings.filterwarnings("ignore", category=FutureWarning)  # arviz's refactor banner

ROOT = Path(__file__).resolve().parents[1]
ESS_RELIABLE = 20.0  # bulk ESS below this is flagged unreliable
RHAT_OK = 1.1


# ---------------------------------------------------------------------------------------------
# settings
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Settings:
    quick: bool
    js: tuple[int, ...]  # part 1
    n_lists: int
    n_chains: int
    table8: tuple[int, int]  # (warmup, samples)
    long: tuple[int, int] | None
    cmp_js: tuple[int, ...]  # part 2
    custom_cmp: tuple[int, int] | None  # custom kernel, 1 list, n_chains vectorised (None: reuse part 1)
    hmcgibbs: tuple[int, int, int]  # (chains, warmup, samples)
    dhmcgibbs: tuple[int, int, int]
    scale_ns: tuple[int, ...]  # part 3 (multiples of 76 = 4 concepts x 19)
    scale_js: tuple[int, ...]
    scale_sweeps: tuple[int, ...]  # sweeps per timed call, per N
    scale_lists: tuple[int, ...]  # word lists per timed call
    repeats: int


FULL = Settings(
    quick=False, js=(3, 5, 10, 15, 20), n_lists=10, n_chains=4, table8=(50, 100), long=(500, 1000),
    cmp_js=(3, 20), custom_cmp=(500, 1000), hmcgibbs=(2, 300, 300), dhmcgibbs=(2, 200, 200),
    scale_ns=(76, 760, 7600), scale_js=(3, 20), scale_sweeps=(200, 40, 6), scale_lists=(1, 10), repeats=3,
)
QUICK = Settings(
    quick=True, js=(3,), n_lists=2, n_chains=2, table8=(50, 100), long=None,
    cmp_js=(3,), custom_cmp=None, hmcgibbs=(1, 20, 20), dhmcgibbs=(1, 5, 5),
    scale_ns=(76,), scale_js=(3,), scale_sweeps=(50,), scale_lists=(1,), repeats=2,
)


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="small sizes, a smoke test (< 3 min)")
    p.add_argument("--parts", default="1,2,3", help="comma-separated parts to run (default 1,2,3)")
    p.add_argument("--out", type=Path, default=None, help="Markdown output file")
    p.add_argument("--cache", type=Path, default=None,
                   help="JAX persistent cache folder (default: a fresh temporary folder, so compiles are cold)")
    p.add_argument("--seed", type=int, default=0, help="scene simulation seed")
    return p.parse_args(argv)


ARGS = parse_args()
SET = QUICK if ARGS.quick else FULL
_TMP_CACHE = None
if ARGS.cache is None:
    _TMP_CACHE = tempfile.mkdtemp(prefix="rescam-bench-jax-")
    os.environ["RESCAM_JAX_CACHE"] = _TMP_CACHE
else:
    os.environ["RESCAM_JAX_CACHE"] = str(ARGS.cache)

from rescam.jaxsetup import configure_jax  # noqa: E402

CACHE_DIR = configure_jax()

import arviz as az  # noqa: E402
import logging  # noqa: E402

logging.getLogger("arviz").setLevel(logging.ERROR)  # one-chain shape warnings in --quick
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import numpyro  # noqa: E402
from jax import lax  # noqa: E402
from numpyro.handlers import reparam  # noqa: E402
from numpyro.infer import MCMC, NUTS, DiscreteHMCGibbs, HMCGibbs  # noqa: E402
from numpyro.infer.reparam import CircularReparam  # noqa: E402

from rescam.config import load_config  # noqa: E402
from rescam.inference.conditionals import Data, update_discrete  # noqa: E402
from rescam.inference.kernel import ReSCAMGibbs  # noqa: E402
from rescam.machine import machine_info  # noqa: E402
from rescam.models.distributions import ChineseRestaurantProcess  # noqa: E402
from rescam.models.rescam import Hyper, rescam_model  # noqa: E402
from rescam.scenes import simulate_experiment1  # noqa: E402

from _report import emit, load_average, markdown_table as table  # noqa: E402

CFG = load_config(overrides={"model.s_max": 10})


# ---------------------------------------------------------------------------------------------
# timing: wall time minus JAX's tracing / lowering / compiling (from its monitoring events)
# ---------------------------------------------------------------------------------------------
class CompileClock:
    """Collects the time spans JAX reports for jaxpr tracing, MLIR lowering and backend compilation
    (which includes persistent-cache retrieval); ``seconds(t0, t1)`` is the length of their union
    inside [t0, t1] (spans nest, so a plain sum would double count)."""

    def __init__(self):
        self.spans: list[tuple[float, float]] = []
        jax.monitoring.register_event_time_span_listener(self._on_span)

    def _on_span(self, event, start, end, **_):
        if event.startswith("/jax/core/compile/"):
            self.spans.append((start, end))

    def seconds(self, t0: float, t1: float) -> float:
        total, cur_a, cur_b = 0.0, None, None
        for a, b in sorted((max(a, t0), min(b, t1)) for a, b in self.spans if b > t0 and a < t1):
            if cur_b is None or a > cur_b:
                if cur_b is not None:
                    total += cur_b - cur_a
                cur_a, cur_b = a, b
            else:
                cur_b = max(cur_b, b)
        if cur_b is not None:
            total += cur_b - cur_a
        return total


CLOCK = CompileClock()


@dataclass
class Timed:
    wall: float
    compile: float

    @property
    def exec(self) -> float:
        return max(self.wall - self.compile, 1e-9)


def timed(fn):
    t0 = time.time()
    out = fn()
    jax.block_until_ready(out)
    t1 = time.time()
    return out, Timed(t1 - t0, CLOCK.seconds(t0, t1))


def log(msg: str):
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# data
# ---------------------------------------------------------------------------------------------
def scenes(j: int, n: int = 76, seed: int | None = None):
    """Experiment I scenes (4 concepts x n/4 utterances, Tables 4-6) with J candidates."""
    assert n % 4 == 0
    return simulate_experiment1(n_candidates=j, seed=ARGS.seed if seed is None else seed,
                                per_concept=n // 4).to_arrays()


def word_lists(a, n_lists: int, seed: int = 1) -> np.ndarray:
    """[L, N, T]: list 0 is the true word list; every other list replaces one real word in ~5% of the
    scenes by a random vocabulary word (a stand-in for Algorithm 1's alternative segmentations)."""
    rng = np.random.default_rng(seed)
    w = np.repeat(a.words[None], n_lists, axis=0).astype(np.int32)
    n_words = a.word_mask.sum(1)
    for l in range(1, n_lists):
        for n in np.flatnonzero(rng.random(a.n_scenes) < 0.05):
            w[l, n, rng.integers(n_words[n])] = rng.integers(a.vocab_size)
    return w


def model_kwargs(a, w, hyper=None):
    return dict(x=jnp.asarray(a.x, jnp.float32), w=jnp.asarray(w, jnp.int32),
                cand_mask=jnp.asarray(a.cand_mask), word_mask=jnp.asarray(a.word_mask),
                hyper=hyper if hyper is not None else Hyper(CFG, a.vocab_size))


# ---------------------------------------------------------------------------------------------
# diagnostics
# ---------------------------------------------------------------------------------------------
@dataclass
class Diag:
    ess: list[float]  # bulk ESS over chains, one per word list
    rhat: list[float]
    chain_ess: list[float]  # per word list: sum over chains of each chain's own bulk ESS

    @property
    def total(self) -> float:
        return float(np.sum(self.ess))

    @property
    def within(self) -> float:
        return float(np.sum(self.chain_ess))

    @property
    def rhat_max(self) -> float:
        return float(np.max(self.rhat))


def diagnose(x) -> Diag:
    """x [chains, draws] or [chains, draws, L]: bulk ESS and rank R-hat over the chains, per list;
    and the sum of single-chain ESS (local mixing only: blind to chains stuck in different modes)."""
    x = np.asarray(x, np.float64)
    if x.ndim == 2:
        x = x[..., None]
    lists = range(x.shape[-1])
    ess = [float(np.squeeze(az.ess(x[..., l], method="bulk"))) for l in lists]
    rhat = [float(np.squeeze(az.rhat(x[..., l]))) if x.shape[0] > 1 else float("nan") for l in lists]
    chain_ess = [sum(float(np.squeeze(az.ess(x[c:c + 1, :, l], method="bulk"))) for c in range(x.shape[0])) for l in lists]
    return Diag(ess, rhat, chain_ess)


def reference_accuracy(pi, true_reference) -> str:
    """pi [chains, draws, (L,) N]: fraction of scenes whose sampled reference is the true one, per
    chain (and list) over the second half of the draws -> 'min-max' over chains (and lists)."""
    pi = np.asarray(pi)
    half = pi[:, pi.shape[1] // 2:]
    acc = (half == np.asarray(true_reference)).mean(axis=-1).mean(axis=1)  # [chains, (L)]
    return f"{acc.min():.2f}–{acc.max():.2f}"


def flag_ess(e: float) -> str:
    return f"{e:.0f}" + (" †" if e < ESS_RELIABLE else "")


def flag_rhat(r: float) -> str:
    if not np.isfinite(r):
        return "–"
    return f"{r:.3f}" + (" ‡" if r > RHAT_OK else "")


# ---------------------------------------------------------------------------------------------
# samplers
# ---------------------------------------------------------------------------------------------
def run_custom(a, w, chains: int, warmup: int, samples: int, key: int):
    mcmc = MCMC(ReSCAMGibbs(), num_warmup=warmup, num_samples=samples, num_chains=chains,
                chain_method="vectorized", progress_bar=False)
    kw = model_kwargs(a, w)

    def go():
        mcmc.run(jax.random.PRNGKey(key), **kw)
        return mcmc.get_samples(group_by_chain=True)

    s, t = timed(go)
    return s, t


class EnumerableCRP(ChineseRestaurantProcess):
    """The CRP of eq. (8) with ``enumerate_support`` (S labels per coordinate), so that
    ``DiscreteHMCGibbs`` treats C as a discrete site and Gibbs-updates one C_n at a time from the
    model's exact log joint. Density unchanged."""

    has_enumerate_support = True

    def enumerate_support(self, expand=True):
        return jnp.arange(self.num_slots)[:, None]


@dataclass(frozen=True)
class EnumerableHyper(Hyper):
    def partition_prior(self, num_items: int):
        p = self.cfg.priors.partition
        assert p.family == "crp"
        return EnumerableCRP(p.alpha, num_items, self.s_max)


# NUTS sees VonMises(nu) as an interval site: sample nu on the real line, wrapped (see shared notes).
CIRCULAR_MODEL = reparam(rescam_model, config={"nu": CircularReparam()})


def _wrap(v):
    return jnp.remainder(v + jnp.pi, 2 * jnp.pi) - jnp.pi


def make_gibbs_fn(a, hyper: Hyper):
    """HMCGibbs's ``gibbs_fn`` for (C, pi, z): our blocked update (sequential CRP Gibbs for C with
    pi, z summed out, then pi | C and z | C) given NUTS's continuous sites."""
    data = Data(distance=jnp.asarray(a.distance), angle=jnp.asarray(a.angle),
                cand_mask=jnp.asarray(a.cand_mask), words=jnp.asarray(a.words, jnp.int32),
                word_mask=jnp.asarray(a.word_mask))

    def gibbs_fn(rng_key, gibbs_sites, hmc_sites):
        sites = {k: hmc_sites[k] for k in ("mu", "lam", "kappa", "phi", "psi")}
        sites["nu"] = _wrap(hmc_sites["nu_unwrapped"]) if "nu" not in hmc_sites else hmc_sites["nu"]
        sites.update(gibbs_sites)
        new = update_discrete(rng_key, data, sites, hyper)
        return {k: jnp.asarray(new[k], jnp.asarray(gibbs_sites[k]).dtype) for k in ("C", "pi", "z")}

    return gibbs_fn


def run_builtin(kind: str, a, chains: int, warmup: int, samples: int, key: int):
    if kind == "HMCGibbs":
        hyper = Hyper(CFG, a.vocab_size)
        kernel = HMCGibbs(NUTS(CIRCULAR_MODEL), gibbs_fn=make_gibbs_fn(a, hyper), gibbs_sites=["C", "pi", "z"])
    elif kind == "DiscreteHMCGibbs":
        hyper = EnumerableHyper(CFG, a.vocab_size)
        kernel = DiscreteHMCGibbs(NUTS(CIRCULAR_MODEL))
    else:
        raise ValueError(kind)
    mcmc = MCMC(kernel, num_warmup=warmup, num_samples=samples, num_chains=chains,
                chain_method="sequential", progress_bar=False)
    kw = model_kwargs(a, a.words, hyper)

    def go():
        mcmc.run(jax.random.PRNGKey(key), **kw)
        return mcmc.get_samples(group_by_chain=True)

    return timed(go)


def sweep_timer(a, w, chains: int, sweeps: int, repeats: int):
    """Pure execution time of one sweep: ``sweeps`` kernel.sample calls in one compiled fori_loop
    (data as arguments), compiled ahead of time; min over ``repeats`` timed calls.
    Returns (seconds per sweep of the whole call, compile seconds of init + loop)."""
    kernel = ReSCAMGibbs()
    kw = model_kwargs(a, w)
    hyper = kw.pop("hyper")
    keys = jax.random.split(jax.random.PRNGKey(0), chains)
    t0 = time.time()
    state = kernel.init(keys, 0, None, (), dict(kw, hyper=hyper))
    jax.block_until_ready(state)

    def loop(state, x, w, cand_mask, word_mask):
        mk = dict(x=x, w=w, cand_mask=cand_mask, word_mask=word_mask, hyper=hyper)
        return lax.fori_loop(0, sweeps, lambda i, s: kernel.sample(s, (), mk), state)

    args = (state, kw["x"], kw["w"], kw["cand_mask"], kw["word_mask"])
    compiled = jax.jit(loop).lower(*args).compile()
    compile_s = time.time() - t0
    jax.block_until_ready(compiled(*args))  # first execution (allocations)
    best = float("inf")
    for _ in range(repeats):
        t = time.time()
        jax.block_until_ready(compiled(*args))
        best = min(best, time.time() - t)
    return best / sweeps, compile_s


# ---------------------------------------------------------------------------------------------
# Markdown (tables: _report.markdown_table)
# ---------------------------------------------------------------------------------------------
def f1(x):
    return f"{x:.1f}"


def f2(x):
    return f"{x:.2f}"


def fms(sec):
    """seconds -> ms with sensible precision."""
    ms = sec * 1e3
    return f"{ms:.3f}" if ms < 1 else f"{ms:.2f}" if ms < 100 else f"{ms:.0f}"


def fnum(x):
    return f"{x:,.0f}" if x >= 100 else f"{x:.1f}" if x >= 1 else f"{x:.3f}"


def machine() -> str:
    info = machine_info()
    vector = " ".join(info.get("vector") or []) or "extensions unknown"
    return (f"{platform.node()}: {info.get('cpu') or platform.processor() or 'cpu'} ({vector}), {os.cpu_count()} cores, "
            f"{platform.system()} {platform.release()}; "
            f"Python {platform.python_version()}, jax {jax.__version__}, numpyro {numpyro.__version__}, "
            f"arviz {az.__version__}, backend {jax.default_backend()}, "
            f"x64={'on' if jax.config.jax_enable_x64 else 'off'}")


# ---------------------------------------------------------------------------------------------
# parts
# ---------------------------------------------------------------------------------------------
def part1(results: dict) -> str:
    L, C = SET.n_lists, SET.n_chains
    lc = L * C
    rows = []
    for j in SET.js:
        a = scenes(j)
        w = word_lists(a, L)
        wu, ns = SET.table8
        log(f"part 1: J={j} Table 8 ({wu}/{ns}), {L} lists x {C} chains: cold run")
        _, cold = run_custom(a, w, C, wu, ns, key=1)
        log(f"part 1: J={j} warm run")
        s, warm = run_custom(a, w, C, wu, ns, key=2)
        runs = [("Table 8", wu, ns, cold, warm, s)]
        if SET.long is not None:
            lw, lsn = SET.long
            log(f"part 1: J={j} long run ({lw}/{lsn})")
            s_long, t_long = run_custom(a, w, C, lw, lsn, key=3)
            runs.append(("long", lw, lsn, t_long, None, s_long))
        for name, wu_, ns_, first, second, samp in runs:
            t_exec = (second or first).exec
            sweeps = wu_ + ns_
            dm, dl = diagnose(samp["mu"]), diagnose(samp["lam"])
            results.setdefault("part1", {})[(j, name)] = dict(
                exec=t_exec, compile=first.compile, mu=dm, lam=dl, warmup=wu_, samples=ns_,
                acc=reference_accuracy(samp["pi"], a.true_reference))
            rows.append([
                j, f"{name} {wu_}/{ns_}", f1(first.compile), f1(first.wall),
                f1(second.wall) if second else "–", f2(t_exec),
                fms(t_exec / sweeps), f"{t_exec / sweeps / lc * 1e6:.1f}",
                f"{flag_ess(dm.total)} ({dm.total / L:.0f})", f"{flag_ess(dl.total)} ({dl.total / L:.0f})",
                fnum(dm.total / t_exec), fnum(dl.total / t_exec),
                fms(t_exec / dm.total), fms(t_exec / dl.total),
                flag_rhat(dm.rhat_max), flag_rhat(dl.rhat_max), reference_accuracy(samp["pi"], a.true_reference),
            ])
    head = ["J", "run (warmup/samples)", "compile cold [s]", "1st run wall [s]", "warm run wall [s]",
            "exec [s]", "ms/sweep per call", "µs/sweep per list-chain",
            f"ESS mu Σ{L} lists (mean)", f"ESS lam Σ{L} lists (mean)", "ESS/s mu", "ESS/s lam",
            "ms/ESS mu", "ms/ESS lam", "R-hat mu (max)", "R-hat lam (max)", "ref. accuracy per list-chain"]
    txt = (f"## 1. Custom kernel, N=76, S_max=10, {L} word lists x {C} chains vectorised in one call\n\n"
           + table(head, rows))
    return txt


def part2(results: dict) -> str:
    C, L = SET.n_chains, SET.n_lists
    rows, ratio_rows = [], []
    for j in SET.cmp_js:
        a = scenes(j)
        entries = {}  # name -> (chains, method, warmup, samples, compile s, exec s, Diag mu, Diag lam)
        own = SET.custom_cmp
        if own is None and not any(k[0] == j for k in results.get("part1", {})):
            own = SET.table8  # --quick --parts 2: no part 1 run to reuse
        if own is not None:
            cw, cs = own
            log(f"part 2: J={j} custom kernel, 1 list x {C} chains ({cw}/{cs})")
            s, t = run_custom(a, a.words, C, cw, cs, key=11)
            entries["custom, 1 list"] = (f"{C} vectorized", C, cw, cs, t.compile, t.exec,
                                         diagnose(s["mu"]), diagnose(s["lam"]),
                                         reference_accuracy(s["pi"], a.true_reference))
        for run in ("long", "Table 8"):  # part 1's L-list run on the same scenes (list 0 = true words)
            p1 = results.get("part1", {}).get((j, run))
            if p1 is not None:
                entries[f"custom, {L} lists (part 1 {run}), per list"] = (
                    f"{L}x{C} vectorized", L * C, p1["warmup"], p1["samples"], p1["compile"], p1["exec"],
                    p1["mu"], p1["lam"], p1["acc"])
                break
        for kind, (ch, wu, ns) in (("HMCGibbs", SET.hmcgibbs), ("DiscreteHMCGibbs", SET.dhmcgibbs)):
            log(f"part 2: J={j} {kind} ({ch} chains sequential, {wu}/{ns})")
            try:
                s, t = run_builtin(kind, a, ch, wu, ns, key=12)
                entries[kind] = (f"{ch} sequential", ch, wu, ns, t.compile, t.exec,
                                 diagnose(s["mu"]), diagnose(s["lam"]),
                                 reference_accuracy(s["pi"], a.true_reference))
            except Exception as err:  # report it, keep the rest of the run
                log(f"part 2: {kind} failed: {type(err).__name__}: {err}")
                entries[kind] = err
        per_ess = {}
        for name, e in entries.items():
            if isinstance(e, Exception):
                rows.append([j, name, "–", "–", "–", "–", f"failed: {type(e).__name__}: {str(e)[:100]}"]
                            + ["–"] * 9)
                continue
            method, n_ch, wu, ns, comp, ex, dm, dl, acc = e
            per_ess[name] = (ex / dm.total, ex / dl.total, dm, dl, ex / dm.within, ex / dl.within)
            rows.append([
                j, name, method, f"{wu}/{ns}", f1(comp), f2(ex), fms(ex / ((wu + ns) * n_ch)),
                f"{flag_ess(dm.total)} / {flag_ess(dl.total)}",
                f"{dm.total / ex:,.1f}", f"{dl.total / ex:,.1f}",
                fms(ex / dm.total), fms(ex / dl.total), flag_rhat(dm.rhat_max), flag_rhat(dl.rhat_max),
                f"{dm.within:.0f} / {dl.within:.0f}", f"{fms(ex / dm.within)} / {fms(ex / dl.within)}", acc,
            ])
        results.setdefault("part2", {})[j] = per_ess
        for cname in [k for k in per_ess if k.startswith("custom")]:
            cm, cl, cdm, cdl, cwm, cwl = per_ess[cname]
            for other in ("DiscreteHMCGibbs", "HMCGibbs"):
                if other not in per_ess:
                    continue
                om, ol, odm, odl, owm, owl = per_ess[other]
                goal = 1000 if other == "DiscreteHMCGibbs" else 30
                note = []
                if min(odm.total, odl.total) < ESS_RELIABLE:
                    note.append(f"{other} ESS < {ESS_RELIABLE:.0f}: unreliable †")
                if max(odm.rhat_max, odl.rhat_max) > RHAT_OK:
                    note.append(f"{other} R-hat > {RHAT_OK} ‡")
                if max(cdm.rhat_max, cdl.rhat_max) > RHAT_OK:
                    note.append(f"custom R-hat > {RHAT_OK} ‡ (chains in different modes)")
                if min(cdm.total, cdl.total) < ESS_RELIABLE:
                    note.append(f"custom ESS < {ESS_RELIABLE:.0f} †")
                ok = "yes" if min(om / cm, ol / cl) >= goal else "no"
                ratio_rows.append([j, cname, other, f"{om / cm:,.0f}x", f"{ol / cl:,.0f}x", f">= {goal}x",
                                   ok, f"{owm / cwm:,.0f}x / {owl / cwl:,.0f}x", "; ".join(note) or "–"])
    head = ["J", "sampler", "chains", "warmup/samples", "compile [s]", "exec [s]",
            "ms/iteration of one chain", "ESS mu / lam", "ESS/s mu", "ESS/s lam", "ms/ESS mu", "ms/ESS lam",
            "R-hat mu", "R-hat lam", "Σ per-chain ESS mu / lam", "ms/per-chain ESS mu / lam",
            "ref. accuracy per chain"]
    rhead = ["J", "custom", "vs", "speed-up per ESS, mu", "speed-up per ESS, lam", "goal", "met",
             "speed-up per per-chain ESS, mu / lam", "notes"]
    return ("## 2. Custom kernel vs NumPyro composite kernels (same scenes)\n\n"
            + table(head, rows) + "\n\n### Ratios: ms per effective sample of the other sampler / of custom\n\n"
            + table(rhead, ratio_rows))


def part3(results: dict) -> str:
    C = SET.n_chains
    rows = []
    for n, sweeps in zip(SET.scale_ns, SET.scale_sweeps):
        for j in SET.scale_js:
            a = scenes(j, n=n)
            row = [n, j]
            for n_lists in SET.scale_lists:
                w = a.words if n_lists == 1 else word_lists(a, n_lists)
                log(f"part 3: N={n} J={j} {n_lists} list(s) x {C} chains, {sweeps} sweeps x {SET.repeats}")
                per, comp = sweep_timer(a, w, C, sweeps, SET.repeats)
                row += [f1(comp), fms(per), f"{per / (n_lists * C) * 1e6:.1f}"]
            rows.append(row)
    head = ["N", "J"]
    for n_lists in SET.scale_lists:
        tag = "1 list" if n_lists == 1 else f"{n_lists} lists"
        head += [f"compile {tag} [s]", f"ms/sweep per call, {tag}", f"µs/sweep per list-chain, {tag}"]
    return (f"## 3. Scaling in N: time per sweep of one compiled call, {C} chains vectorised "
            f"(pure execution, min over {SET.repeats} repeats)\n\n" + table(head, rows))


def main():
    parts = {int(p) for p in ARGS.parts.split(",") if p.strip()}
    out = ARGS.out or ROOT / "benchmarks" / "results" / ("kernel-quick.md" if SET.quick else "kernel.md")
    start = time.time()
    load0 = load_average()
    stamp = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    results: dict = {}
    sections = []
    if 1 in parts:
        sections.append(part1(results))
    if 2 in parts:
        sections.append(part2(results))
    if 3 in parts:
        sections.append(part3(results))
    minutes = (time.time() - start) / 60
    head = (f"# ReSCAM kernel benchmarks ({'quick' if SET.quick else 'full'})\n\n"
            f"- date: {stamp}; total wall time {minutes:.1f} min\n- machine: {machine()}\n"
            f"- load average (1/5/15 min) at start {load0}, at end {load_average()} "
            "(other processes share the CPU: timings are noisy)\n"
            f"- JAX persistent cache: {'fresh temporary folder (cold compiles)' if _TMP_CACHE else CACHE_DIR}\n"
            f"- command: `{' '.join([Path(sys.executable).name] + sys.argv)}`\n"
            f"- † ESS < {ESS_RELIABLE:.0f} (unreliable estimate); ‡ R-hat > {RHAT_OK}\n")
    text = head + "\n" + "\n\n".join(sections) + "\n"
    emit(text, out)
    log(f"wrote {out} ({minutes:.1f} min)")
    if _TMP_CACHE:
        shutil.rmtree(_TMP_CACHE, ignore_errors=True)


if __name__ == "__main__":
    main()
