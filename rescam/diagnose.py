"""MCMC convergence diagnostics of a ``rescam learn`` run directory (docs/diagnostics.md).

:func:`diagnose` reads ``posterior.nc`` (and ``config.toml`` when present) of one run and writes a
Markdown report with PNG figures: rank-normalised split R-hat and bulk / tail ESS (Vehtari et al.
2021, via ArviZ) of

* the permutation-invariant quantities: log joint density, number of occupied concepts, mu, lam;
* the concept parameters nu and kappa after label alignment: every draw's labels are mapped to the
  clusters of a reference partition (the point-estimate partition, VI or Dahl as in the run's
  config) by majority overlap of C -- the same rule as :func:`rescam.inference.estimate.point_estimate`.
  nu is circular, so it is diagnosed as the unwrapped angle relative to the reference circular mean,
  ``wrap(nu - nu_ref)`` in (-180, 180] degrees;

trace and rank plots, the kappa MH acceptance rate, the acceptance of ReSCAM+O's role-exchange
moves (when the run made them), and a plain verdict per quantity.
:func:`diagnose_many` compares several runs (e.g. burn-in 50 / 500, iterations 100 / 1000 of
Appendix B) in one table.
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable

import rescam.inference.fit  # noqa: F401  (first: turns off ArviZ's Numba path, see there)

import arviz as az  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from rescam.inference.estimate import PARTITION_ESTIMATORS, align_labels, circular_mean  # noqa: E402
from rescam.inference.fit import role_move_rates  # noqa: E402

__all__ = ["QuantityDiagnostic", "DiagnosticsReport", "ComparisonReport", "diagnose", "diagnose_many",
           "INVARIANT_QUANTITIES"]

INVARIANT_QUANTITIES = ("log_joint", "n_occupied", "mu", "lam")
_REQUIRED_POSTERIOR = ("mu", "lam", "nu", "kappa", "C")
_REQUIRED_STATS = ("log_joint", "n_occupied")


@dataclass(frozen=True)
class QuantityDiagnostic:
    """One diagnosed scalar: ``name`` as in the report (``nu[0]`` is aligned reference concept 0)."""

    name: str
    kind: str  # "invariant" or "aligned"
    rhat: float
    ess_bulk: float
    ess_tail: float
    converged: bool
    note: str = ""

    @property
    def verdict(self) -> str:
        return "converged" if self.converged else "not converged"


@dataclass(frozen=True)
class DiagnosticsReport:
    """What :func:`diagnose` found and wrote. ``quantities`` in report order; ``figures`` by name."""

    run_dir: Path
    out_dir: Path
    report_path: Path
    summary_path: Path
    figures: dict[str, Path]
    quantities: tuple[QuantityDiagnostic, ...]
    rhat_threshold: float
    ess_threshold: float
    n_chains: int
    n_draws: int
    num_warmup: int | None
    partition_method: str
    n_reference_concepts: int
    alignment_overlap: float  # mean over draws of the share of scenes whose label is their cluster's
    alignment_merged_draws: float  # share of draws in which two reference clusters share one label
    kappa_accept_prob: float | None
    kappa_accept_by_chain: tuple[float, ...] | None
    kappa_target_accept: float | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    # ReSCAM+O with inference.role_moves: share of draws whose sweep accepted each role exchange,
    # {move: rate} over all chains, and per chain; None when the run has no such moves
    role_move_accept: dict[str, float] | None = None
    role_move_accept_by_chain: dict[str, tuple[float, ...]] | None = None

    def __getitem__(self, name: str) -> QuantityDiagnostic:
        for q in self.quantities:
            if q.name == name:
                return q
        raise KeyError(f"no diagnosed quantity {name!r} (have {[q.name for q in self.quantities]})")

    @property
    def converged(self) -> bool:
        """Every diagnosed quantity passes both thresholds."""
        return all(q.converged for q in self.quantities)

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("run_dir", "out_dir", "report_path", "summary_path"):
            d[k] = str(d[k])
        d["figures"] = {k: str(v) for k, v in self.figures.items()}
        d["quantities"] = [dict(asdict(q), verdict=q.verdict) for q in self.quantities]
        d["converged"] = self.converged
        return d


@dataclass(frozen=True)
class ComparisonReport:
    """What :func:`diagnose_many` wrote: one report per run and the comparison table."""

    reports: tuple[DiagnosticsReport, ...]
    table_path: Path  # Markdown
    csv_path: Path
    labels: tuple[str, ...]


# ---------------------------------------------------------------------------------------------
# Reading a run directory
# ---------------------------------------------------------------------------------------------

def _load_run(run_dir: Path) -> tuple[az.InferenceData, dict]:
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise ValueError(f"{run_dir}: run directory does not exist")
    if not run_dir.is_dir():
        raise ValueError(f"{run_dir}: not a directory (expected a `rescam learn --out` run directory)")
    post = run_dir / "posterior.nc"
    if not post.is_file():
        raise ValueError(f"{run_dir}: no posterior.nc (not a `rescam learn` run directory?)")
    try:
        idata = az.from_netcdf(str(post), engine="h5netcdf")
    except Exception as err:  # noqa: BLE001  (h5py / xarray raise many kinds)
        raise ValueError(f"{post}: cannot read as ArviZ InferenceData: {type(err).__name__}: {err}") from None
    groups = set(idata.groups())
    if "posterior" not in groups or "sample_stats" not in groups:
        raise ValueError(f"{post}: needs groups posterior and sample_stats, has {sorted(groups)}")
    missing = [v for v in _REQUIRED_POSTERIOR if v not in idata.posterior]
    missing += [f"sample_stats.{v}" for v in _REQUIRED_STATS if v not in idata.sample_stats]
    if missing:
        raise ValueError(f"{post}: lacks variable(s) {missing}")
    if idata.posterior.sizes.get("draw", 0) < 4:
        raise ValueError(f"{post}: only {idata.posterior.sizes.get('draw', 0)} draws per chain; "
                         "R-hat / ESS need at least 4")
    cfg: dict = {}
    cfg_path = run_dir / "config.toml"
    if cfg_path.is_file():
        try:
            cfg = tomllib.loads(cfg_path.read_text())
        except tomllib.TOMLDecodeError as err:
            raise ValueError(f"{cfg_path}: invalid TOML: {err}") from None
    return idata, cfg


# ---------------------------------------------------------------------------------------------
# Diagnostics
# ---------------------------------------------------------------------------------------------

def _wrap_deg(x: np.ndarray) -> np.ndarray:
    """Angle difference (radians) to degrees in (-180, 180]."""
    return np.degrees(np.angle(np.exp(1j * x)))


def _aligned(idata: az.InferenceData, method: str) -> tuple[xr.Dataset, dict]:
    """Label-aligned nu (as wrapped deviation from the reference mean, degrees) and kappa."""
    post = idata.posterior
    n_chains, n_draws = post.sizes["chain"], post.sizes["draw"]
    C = np.asarray(post["C"].values, dtype=np.int64).reshape(n_chains * n_draws, -1)
    nu = np.asarray(post["nu"].values, dtype=np.float64).reshape(n_chains * n_draws, -1)
    kappa = np.asarray(post["kappa"].values, dtype=np.float64).reshape(n_chains * n_draws, -1)
    S = nu.shape[1]
    _, partition = PARTITION_ESTIMATORS[method](C)
    lab = align_labels(C, partition, S)  # [D, K]
    K = lab.shape[1]
    rows = np.arange(C.shape[0])[:, None]
    nu_al, kappa_al = nu[rows, lab], kappa[rows, lab]  # [D, K]
    ref_nu = circular_mean(nu_al, axis=0)  # [K] radians in [0, 2 pi)
    dev = _wrap_deg(nu_al - ref_nu[None, :])
    overlap = float(np.mean(np.take_along_axis(lab, np.broadcast_to(partition, C.shape), axis=1) == C))
    merged = float(np.mean([len(np.unique(r)) < K for r in lab]))
    shape = (n_chains, n_draws, K)
    ds = xr.Dataset(
        {"nu_dev_deg": (("chain", "draw", "ref_concept"), dev.reshape(shape)),
         "kappa": (("chain", "draw", "ref_concept"), kappa_al.reshape(shape))},
        coords={"chain": post["chain"].values, "draw": post["draw"].values, "ref_concept": np.arange(K)},
    )
    info = dict(partition=partition, ref_nu_deg=np.degrees(ref_nu), sizes=np.bincount(partition, minlength=K),
                overlap=overlap, merged=merged, K=K)
    return ds, info


def _diagnose_dataset(ds: xr.Dataset) -> tuple[xr.Dataset, xr.Dataset, xr.Dataset]:
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # constant quantities: 0 / 0, reported as such
        return az.rhat(ds, method="rank"), az.ess(ds, method="bulk"), az.ess(ds, method="tail")


def _quantity(name: str, kind: str, values: np.ndarray, rhat: float, bulk: float, tail: float,
              rhat_threshold: float, ess_threshold: float) -> QuantityDiagnostic:
    note = ""
    if np.all(values == values.flat[0]):
        # constant over every draw of every chain: the chains agree exactly (R-hat is undefined)
        return QuantityDiagnostic(name, kind, float("nan"), float("nan"), float("nan"), True,
                                  "constant in every draw of every chain")
    ok_r = bool(np.isfinite(rhat) and rhat < rhat_threshold)
    ok_e = bool(np.isfinite(bulk) and bulk >= ess_threshold)
    if not ok_r:
        note = f"R-hat >= {rhat_threshold:g}" if np.isfinite(rhat) else "R-hat not finite"
    if not ok_e:
        note = (note + "; " if note else "") + f"bulk ESS < {ess_threshold:g}"
    return QuantityDiagnostic(name, kind, float(rhat), float(bulk), float(tail), ok_r and ok_e, note)


# ---------------------------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------------------------

def _save(axes, path: Path) -> Path:
    fig = np.asarray(axes).ravel()[0].get_figure()
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def _figures(inv: xr.Dataset, al: xr.Dataset, quantities, out: Path, rhat_threshold: float) -> dict[str, Path]:
    with warnings.catch_warnings():
        # ArviZ 0.23 + matplotlib 3.11 deprecation noise, and KDEs of constant quantities
        warnings.simplefilter("ignore", matplotlib.MatplotlibDeprecationWarning)
        warnings.filterwarnings("ignore", message="Your data appears to have a single value")
        return _draw_figures(inv, al, quantities, out, rhat_threshold)


def _draw_figures(inv: xr.Dataset, al: xr.Dataset, quantities, out: Path, rhat_threshold: float) -> dict[str, Path]:
    figs: dict[str, Path] = {}
    inv_data = az.convert_to_inference_data(inv)
    al_data = az.convert_to_inference_data(al)
    figs["trace_invariant"] = _save(az.plot_trace(inv_data, compact=False, show=False), out / "trace_invariant.png")
    figs["rank_invariant"] = _save(az.plot_rank(inv_data, show=False), out / "rank_invariant.png")
    figs["trace_aligned"] = _save(az.plot_trace(al_data, compact=True, show=False), out / "trace_aligned.png")
    figs["rank_aligned"] = _save(az.plot_rank(al_data, show=False), out / "rank_aligned.png")
    # summary: R-hat and bulk ESS per quantity, with the thresholds
    names = [q.name for q in quantities]
    r = np.array([q.rhat for q in quantities])
    e = np.array([q.ess_bulk for q in quantities])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, max(3.0, 0.25 * len(names) + 1)), sharey=True)
    y = np.arange(len(names))
    colours = ["tab:green" if q.converged else "tab:red" for q in quantities]
    a1.barh(y, np.nan_to_num(r - 1.0, nan=0.0), left=1.0, color=colours)
    a1.axvline(rhat_threshold, color="k", ls="--", lw=1)
    a1.set_xlabel("rank-normalised split R-hat")
    a1.set_yticks(y, names)
    a1.invert_yaxis()
    a2.barh(y, np.nan_to_num(e, nan=0.0), color=colours)
    a2.set_xlabel("bulk ESS (all chains)")
    figs["summary"] = _save(np.array([a1, a2]), out / "rhat_ess.png")
    return figs


# ---------------------------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------------------------

def _fmt(x: float, digits: int = 3) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _markdown(rep: DiagnosticsReport, info: dict) -> str:
    out = rep.out_dir
    rel = {k: p.relative_to(out) if p.is_relative_to(out) else p for k, p in rep.figures.items()}
    lines = [
        f"# Convergence diagnostics: `{rep.run_dir}`",
        "",
        f"**Overall: {'converged' if rep.converged else 'not converged'}** "
        f"({sum(q.converged for q in rep.quantities)} of {len(rep.quantities)} quantities pass).",
        "",
        f"- Chains: {rep.n_chains}; draws per chain after burn-in: {rep.n_draws}; "
        f"burn-in (num_warmup): {rep.num_warmup if rep.num_warmup is not None else 'unknown (no config.toml)'}.",
        f"- Verdict rule: a quantity is **converged** when its rank-normalised split R-hat < "
        f"{rep.rhat_threshold:g} **and** its bulk ESS (total over all chains) >= {rep.ess_threshold:g}; "
        "otherwise **not converged**. Tail ESS is reported but not used in the verdict. "
        "(R-hat and ESS: ArviZ `az.rhat(method='rank')`, `az.ess(method='bulk' / 'tail')`, Vehtari et al. 2021.)",
        "",
        "## Label alignment (nu, kappa)",
        "",
        f"Concept labels switch under the CRP, so raw per-label nu / kappa are not diagnosable. A reference "
        f"partition is taken as the point-estimate partition (`{rep.partition_method}` estimator over the pooled "
        f"draws of all chains; {rep.n_reference_concepts} concepts, sizes "
        f"{', '.join(str(int(s)) for s in info['sizes'])}). In every draw, reference concept k is mapped to the "
        "label that most of its scenes carry in C (majority overlap, as in the point estimate), and that label's "
        "nu / kappa are used.",
        f"Mean share of scenes whose label agrees with their reference concept's mapped label: "
        f"{rep.alignment_overlap:.3f}; draws in which two reference concepts map to one label: "
        f"{100 * rep.alignment_merged_draws:.1f}%.",
        "",
        "nu is circular: it is diagnosed as the **unwrapped angle relative to the reference circular mean**, "
        "`nu_dev = wrap(nu - nu_ref)` in (-180, 180] degrees (reference means: "
        + ", ".join(f"{k}: {a:.1f}°" for k, a in enumerate(info["ref_nu_deg"])) + ").",
        "",
        "## R-hat and ESS",
        "",
        "| quantity | kind | R-hat | bulk ESS | tail ESS | verdict | note |",
        "|---|---|---:|---:|---:|---|---|",
    ]
    for q in rep.quantities:
        lines.append(f"| {q.name} | {q.kind} | {_fmt(q.rhat, 4)} | {_fmt(q.ess_bulk, 1)} | "
                     f"{_fmt(q.ess_tail, 1)} | {q.verdict} | {q.note} |")
    lines += ["", "## kappa Metropolis-Hastings acceptance", ""]
    if rep.kappa_accept_prob is None:
        lines.append("Not recorded in this run (no `sample_stats.kappa_accept_prob`).")
    else:
        tgt = f" (target {rep.kappa_target_accept:g})" if rep.kappa_target_accept is not None else ""
        lines.append(f"Mean acceptance probability after burn-in: {rep.kappa_accept_prob:.3f}{tgt}; per chain: "
                     + ", ".join(f"{a:.3f}" for a in rep.kappa_accept_by_chain) + ".")
    if rep.role_move_accept is not None:
        lines += _role_move_lines(rep)
    lines += ["", "## Figures", "",
              f"![R-hat and ESS]({rel['summary']})", "",
              f"Trace plots, permutation-invariant quantities: ![trace]({rel['trace_invariant']})", "",
              f"Rank plots, permutation-invariant quantities: ![rank]({rel['rank_invariant']})", "",
              f"Trace plots, aligned nu_dev_deg / kappa: ![trace]({rel['trace_aligned']})", "",
              f"Rank plots, aligned nu_dev_deg / kappa: ![rank]({rel['rank_aligned']})", ""]
    if rep.notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in rep.notes] + [""]
    return "\n".join(lines)


def _role_move_lines(rep: DiagnosticsReport) -> list[str]:
    lines = ["", "## Role-exchange moves (ReSCAM+O)", "",
             "Share of draws after burn-in whose sweep accepted each move of `inference/role_moves.py` "
             "(every scene's word roles exchanged at once). A move that is never accepted leaves the chain "
             "to single-scene Gibbs steps between role modes; a share that differs much between chains says "
             "the chains sit in different role modes.", "",
             "| move | all chains | per chain |", "|---|---:|---|"]
    for move, rate in rep.role_move_accept.items():
        lines.append(f"| {move} | {rate:.3f} | "
                     + ", ".join(f"{a:.3f}" for a in rep.role_move_accept_by_chain[move]) + " |")
    return lines


# ---------------------------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------------------------

def diagnose(run_dir: Path, out: Path | None = None, *, rhat_threshold: float = 1.01,
             ess_threshold: float = 100) -> DiagnosticsReport:
    """Diagnose the run in ``run_dir`` and write ``report.md``, ``summary.json`` and PNGs to ``out``
    (default ``run_dir/diagnostics/``). ``ess_threshold`` is on the bulk ESS summed over all chains.

    Raises ValueError naming the path when ``run_dir`` is missing or is not a readable run directory.
    """
    run_dir = Path(run_dir)
    if not (rhat_threshold > 1.0):
        raise ValueError(f"rhat_threshold: must be > 1, got {rhat_threshold}")
    if not (ess_threshold >= 0):
        raise ValueError(f"ess_threshold: must be >= 0, got {ess_threshold}")
    idata, cfg = _load_run(run_dir)
    out = run_dir / "diagnostics" if out is None else Path(out)
    out.mkdir(parents=True, exist_ok=True)

    post, stats = idata.posterior, idata.sample_stats
    inf_cfg = cfg.get("inference", {})
    method = cfg.get("estimate", {}).get("partition", "vi")
    notes = []
    if method not in PARTITION_ESTIMATORS:
        notes.append(f"config estimate.partition={method!r} unknown; used 'vi'")
        method = "vi"
    if not cfg:
        notes.append("no config.toml: burn-in unknown, reference partition by 'vi'")

    inv = xr.Dataset({
        "log_joint": stats["log_joint"].astype(np.float64),
        "n_occupied": stats["n_occupied"].astype(np.float64),
        "mu": post["mu"].astype(np.float64),
        "lam": post["lam"].astype(np.float64),
    })
    al, info = _aligned(idata, method)

    quantities: list[QuantityDiagnostic] = []
    for ds, kind in ((inv, "invariant"), (al, "aligned")):
        rhat, bulk, tail = _diagnose_dataset(ds)
        for var in ds.data_vars:
            if "ref_concept" in ds[var].dims:
                for k in range(ds.sizes["ref_concept"]):
                    label = f"{'nu' if var == 'nu_dev_deg' else var}[{k}]"
                    sel = dict(ref_concept=k)
                    quantities.append(_quantity(
                        label, kind, ds[var].isel(sel).values, float(rhat[var].isel(sel)),
                        float(bulk[var].isel(sel)), float(tail[var].isel(sel)), rhat_threshold, ess_threshold))
            else:
                quantities.append(_quantity(var, kind, ds[var].values, float(rhat[var]), float(bulk[var]),
                                            float(tail[var]), rhat_threshold, ess_threshold))

    acc = by_chain = None
    if "kappa_accept_prob" in stats:
        a = np.asarray(stats["kappa_accept_prob"].values, dtype=np.float64)
        acc, by_chain = float(a.mean()), tuple(float(x) for x in a.mean(axis=1))
    else:
        notes.append("kappa MH acceptance not recorded")

    figures = _figures(inv, al, quantities, out, rhat_threshold)
    role_rate, role_by_chain = role_move_rates(stats) if "role_move_accepted" in stats else (None, None)
    rep = DiagnosticsReport(
        run_dir=run_dir, out_dir=out, report_path=out / "report.md", summary_path=out / "summary.json",
        figures=figures, quantities=tuple(quantities), rhat_threshold=float(rhat_threshold),
        ess_threshold=float(ess_threshold), n_chains=int(post.sizes["chain"]), n_draws=int(post.sizes["draw"]),
        num_warmup=int(inf_cfg["num_warmup"]) if "num_warmup" in inf_cfg else None,
        partition_method=method, n_reference_concepts=int(info["K"]),
        alignment_overlap=info["overlap"], alignment_merged_draws=info["merged"],
        kappa_accept_prob=acc, kappa_accept_by_chain=by_chain,
        kappa_target_accept=float(inf_cfg["kappa_target_accept"]) if "kappa_target_accept" in inf_cfg else None,
        notes=tuple(notes), role_move_accept=role_rate, role_move_accept_by_chain=role_by_chain,
    )
    rep.report_path.write_text(_markdown(rep, info))
    rep.summary_path.write_text(json.dumps(_jsonable(rep.to_dict()), indent=2) + "\n")
    return rep


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _labels(run_dirs: list[Path]) -> list[str]:
    names = [p.resolve().name or str(p) for p in run_dirs]
    if len(set(names)) == len(names):
        return names
    return [f"{i}-{n}" for i, n in enumerate(names)]


def diagnose_many(run_dirs: Iterable[Path], out: Path, *, rhat_threshold: float = 1.01,
                  ess_threshold: float = 100) -> ComparisonReport:
    """Diagnose every run (reports under ``out/<run name>/``) and write ``out/comparison.md`` and
    ``out/comparison.csv``: one row per run and quantity (run, burn-in, draws per chain, chains,
    quantity, R-hat, bulk / tail ESS, verdict). Every run dir is checked before anything is written."""
    run_dirs = [Path(p) for p in run_dirs]
    if not run_dirs:
        raise ValueError("run_dirs: give at least one run directory")
    for p in run_dirs:  # fail before writing anything
        _load_run(p)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    labels = _labels(run_dirs)
    reports = tuple(diagnose(p, out / lab, rhat_threshold=rhat_threshold, ess_threshold=ess_threshold)
                    for p, lab in zip(run_dirs, labels))
    header = ["run", "burn_in", "draws_per_chain", "chains", "quantity", "rhat", "ess_bulk", "ess_tail", "verdict"]
    rows = []
    for lab, rep in zip(labels, reports):
        for q in rep.quantities:
            rows.append([lab, "" if rep.num_warmup is None else rep.num_warmup, rep.n_draws, rep.n_chains,
                         q.name, q.rhat, q.ess_bulk, q.ess_tail, q.verdict])
    csv_path = out / "comparison.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([[("" if isinstance(v, float) and not math.isfinite(v) else v) for v in r] for r in rows])
    md = [f"# Convergence comparison of {len(reports)} runs", "",
          f"Verdict: converged when rank-normalised split R-hat < {rhat_threshold:g} and bulk ESS (total over "
          f"chains) >= {ess_threshold:g}. nu / kappa are label-aligned to each run's own reference partition "
          "(see the per-run reports), so `nu[k]` of two runs need not be the same concept.", "",
          "| run | overall | burn-in | draws/chain | chains | report |", "|---|---|---:|---:|---:|---|"]
    for lab, rep in zip(labels, reports):
        md.append(f"| {lab} | {'converged' if rep.converged else 'not converged'} | "
                  f"{rep.num_warmup if rep.num_warmup is not None else '?'} | {rep.n_draws} | {rep.n_chains} | "
                  f"[{lab}/report.md]({lab}/report.md) |")
    md += ["", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        md.append("| " + " | ".join(_fmt(v, 4) if isinstance(v, float) else str(v) for v in r) + " |")
    table_path = out / "comparison.md"
    table_path.write_text("\n".join(md) + "\n")
    return ComparisonReport(reports, table_path, csv_path, tuple(labels))
