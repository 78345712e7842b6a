"""`rescam.diagnose`: convergence reports of run directories.

Done-when: a 4-chain Experiment I fit with burn-in 5 / 10 samples is flagged not converged (R-hat)
for at least one of mu / lam / log joint, and the Table 8 run (burn-in 50, 100 samples, 4 chains) is
converged for mu and lam at R-hat < 1.01. Both fits are real (fixed seed 0) and short enough for the
default suite (a few seconds each once compiled)."""

import csv
import json

import arviz as az
import numpy as np
import pytest

from rescam.config import load_config
from rescam.diagnose import INVARIANT_QUANTITIES, diagnose, diagnose_many
from rescam.inference.role_moves import MOVES
from rescam.learn import learn, write_run
from rescam.scenes import simulate_experiment1, simulate_experiment2

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = ("summary", "trace_invariant", "rank_invariant", "trace_aligned", "rank_aligned")


def _run(tmp_path_factory, name, warmup, samples):
    cfg = load_config(overrides={"inference.num_warmup": warmup, "inference.num_samples": samples,
                                 "inference.num_chains": 4, "inference.seed": 0})
    result = learn(simulate_experiment1(3, seed=0), cfg)
    out = tmp_path_factory.mktemp(name) / "run"
    write_run(result, out, cfg)
    return out


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    return _run(tmp_path_factory, "short", 5, 10)


@pytest.fixture(scope="module")
def table8_run(tmp_path_factory):
    return _run(tmp_path_factory, "table8", 50, 100)


def _check_outputs(rep):
    assert rep.report_path.is_file() and rep.report_path.name == "report.md"
    assert set(FIGURES) <= set(rep.figures)
    for name in FIGURES:
        path = rep.figures[name]
        assert path.is_file() and path.parent == rep.out_dir, name
        assert path.read_bytes()[:8] == PNG_MAGIC, name
    text = rep.report_path.read_text()
    for name in FIGURES:  # every figure is linked, relative to the report
        assert f"({rep.figures[name].name})" in text
    return text


def test_short_run_is_flagged_not_converged(short_run):
    rep = diagnose(short_run)
    assert rep.out_dir == short_run / "diagnostics"  # the default place
    _check_outputs(rep)
    assert (rep.n_chains, rep.n_draws, rep.num_warmup) == (4, 10, 5)
    flagged = [n for n in ("mu", "lam", "log_joint") if rep[n].rhat >= 1.01]
    assert flagged, {n: rep[n].rhat for n in ("mu", "lam", "log_joint")}
    assert all(rep[n].verdict == "not converged" for n in flagged)
    assert not rep.converged
    assert "not converged" in rep.report_path.read_text()


def test_table8_run_is_converged_for_mu_and_lam(table8_run, tmp_path):
    rep = diagnose(table8_run, tmp_path / "diag")
    _check_outputs(rep)
    assert (rep.n_chains, rep.n_draws, rep.num_warmup) == (4, 100, 50)
    for name in ("mu", "lam"):
        q = rep[name]
        assert q.rhat < 1.01 and q.ess_bulk >= 100 and q.verdict == "converged", q


def test_report_structure(table8_run, tmp_path):
    rep = diagnose(table8_run, tmp_path / "d", rhat_threshold=1.05, ess_threshold=50)
    text = _check_outputs(rep)
    # every invariant quantity and one aligned nu / kappa per reference concept, in the table
    names = [q.name for q in rep.quantities]
    K = rep.n_reference_concepts
    assert K >= 1
    assert names == list(INVARIANT_QUANTITIES) + [f"nu[{k}]" for k in range(K)] + [f"kappa[{k}]" for k in range(K)]
    for q in rep.quantities:
        assert f"| {q.name} | {q.kind} |" in text
        assert q.verdict in ("converged", "not converged")
    # thresholds, alignment method, nu treatment and acceptance rate are stated
    assert "R-hat < 1.05" in text and ">= 50" in text
    assert "majority overlap" in text and "`vi` estimator" in text
    assert "unwrapped angle relative to the reference circular mean" in text
    assert 0.0 < rep.kappa_accept_prob < 1.0 and len(rep.kappa_accept_by_chain) == 4
    assert "acceptance probability" in text
    assert 0.9 < rep.alignment_overlap <= 1.0
    summary = json.loads(rep.summary_path.read_text())
    assert summary["rhat_threshold"] == 1.05 and summary["ess_threshold"] == 50
    assert [q["name"] for q in summary["quantities"]] == names
    # ReSCAM has no role-exchange moves: no section, no rates
    assert rep.role_move_accept is None and summary["role_move_accept"] is None
    assert "Role-exchange moves" not in text


def test_rescam_o_run_reports_each_role_moves_acceptance(tmp_path):
    """A ReSCAM+O TRUEWORDS run (Experiment II scenes, moves on by default) stores each sweep's
    flags [chain, draw, move], and the report gives, per move and per chain, the share of draws that
    accepted it. On these words the moves are never accepted, so the run's flags are replaced by a
    known pattern that a wrong axis or move order would report differently."""
    cfg = load_config(overrides={"inference.num_warmup": 5, "inference.num_samples": 10,
                                 "inference.num_chains": 2, "inference.seed": 0})
    assert cfg.inference.role_moves
    out = tmp_path / "run"
    write_run(learn(simulate_experiment2(3, seed=0), cfg, objects=True), out, cfg)
    idata = az.from_netcdf(str(out / "posterior.nc"))
    assert idata.sample_stats["role_move_accepted"].shape == (2, 10, len(MOVES))
    flags = np.zeros((2, 10, len(MOVES)), bool)
    flags[0, :, 0] = True          # location_object: every draw of chain 0, none of chain 1
    flags[1, :5, 1] = True         # location_other: half of chain 1's draws
    idata.sample_stats["role_move_accepted"].values = flags         # object_other: never
    idata = az.InferenceData(posterior=idata.posterior.load(), sample_stats=idata.sample_stats.load())
    (out / "posterior.nc").unlink()
    idata.to_netcdf(str(out / "posterior.nc"), engine="h5netcdf")
    rep = diagnose(out)
    assert rep.role_move_accept == {"location_object": 0.5, "location_other": 0.25, "object_other": 0.0}
    assert rep.role_move_accept_by_chain == {"location_object": (1.0, 0.0), "location_other": (0.0, 0.5),
                                             "object_other": (0.0, 0.0)}
    text = rep.report_path.read_text()
    assert "## Role-exchange moves (ReSCAM+O)" in text
    assert "| location_object | 0.500 | 1.000, 0.000 |" in text and "| location_other | 0.250 | 0.000, 0.500 |" in text
    assert json.loads(rep.summary_path.read_text())["role_move_accept"] == rep.role_move_accept


def test_diagnose_many_one_row_per_run_and_quantity(short_run, table8_run, tmp_path):
    cmp = diagnose_many([short_run, table8_run], tmp_path / "cmp")
    assert len(cmp.reports) == 2 and len(set(cmp.labels)) == 2  # both dirs are named "run"
    assert cmp.table_path.is_file() and cmp.csv_path.is_file()
    rows = list(csv.DictReader(cmp.csv_path.open()))
    assert len(rows) == sum(len(r.quantities) for r in cmp.reports)
    by = {(r["run"], r["quantity"]): r for r in rows}
    short, t8 = cmp.labels
    assert by[(short, "mu")]["burn_in"] == "5" and by[(t8, "mu")]["draws_per_chain"] == "100"
    assert by[(t8, "lam")]["verdict"] == "converged"
    text = cmp.table_path.read_text()
    assert text.count(f"| {short} | 5 | 10 | 4 |") == len(cmp.reports[0].quantities)
    for lab, rep in zip(cmp.labels, cmp.reports):
        assert rep.report_path == tmp_path / "cmp" / lab / "report.md" and rep.report_path.is_file()


def test_bad_run_dirs_give_value_errors_naming_the_path(tmp_path, short_run):
    missing = tmp_path / "nope"
    with pytest.raises(ValueError, match="nope.*does not exist"):
        diagnose(missing)
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    with pytest.raises(ValueError, match="file.txt.*not a directory"):
        diagnose(a_file)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="empty.*no posterior.nc"):
        diagnose(empty)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "posterior.nc").write_bytes(b"not netcdf")
    with pytest.raises(ValueError, match="broken/posterior.nc.*cannot read"):
        diagnose(broken)
    with pytest.raises(ValueError, match="nope"):  # diagnose_many checks every dir before writing
        diagnose_many([short_run, missing], tmp_path / "cmp")
    assert not (tmp_path / "cmp").exists()


def test_alignment_undoes_label_switching_and_wraps_nu(tmp_path):
    """Synthetic run: each chain stores the same two concepts under different labels, one concept's
    nu straddles 0 = 2 pi. Raw per-label nu disagrees across chains; aligned nu / kappa converge."""
    rng = np.random.default_rng(0)
    chains, draws, N, S = 4, 200, 20, 5
    truth = np.repeat([0, 1], N // 2)
    labels = [(0, 1), (3, 2), (1, 4), (2, 0)]  # chain c calls concept 0 labels[c][0], ...
    C = np.empty((chains, draws, N), np.int32)
    nu = rng.uniform(0, 2 * np.pi, (chains, draws, S)).astype(np.float32)  # empty slots: prior noise
    kappa = rng.lognormal(3.0, 0.3, (chains, draws, S)).astype(np.float32)
    for c, (a, b) in enumerate(labels):
        C[c] = np.where(truth == 0, a, b)
        nu[c, :, a] = np.mod(rng.normal(0.0, 0.05, draws), 2 * np.pi)  # around 0 / 2 pi
        nu[c, :, b] = rng.normal(np.pi / 2, 0.05, draws)
        kappa[c, :, a] = rng.normal(30.0, 2.0, draws)
        kappa[c, :, b] = rng.normal(10.0, 1.0, draws)
    idata = az.from_dict(
        posterior={"mu": rng.normal(1, 0.1, (chains, draws)), "lam": rng.gamma(5, 1, (chains, draws)),
                   "nu": nu, "kappa": kappa, "C": C},
        sample_stats={"log_joint": rng.normal(-100, 1, (chains, draws)),
                      "n_occupied": np.full((chains, draws), 2, np.int32)},
        dims={"nu": ["concept"], "kappa": ["concept"], "C": ["scene"]},
    )
    run = tmp_path / "synthetic"
    run.mkdir()
    idata.to_netcdf(str(run / "posterior.nc"), engine="h5netcdf")
    rep = diagnose(run)  # no config.toml and no kappa acceptance: both noted, not fatal
    assert rep.num_warmup is None and rep.kappa_accept_prob is None
    assert rep.n_reference_concepts == 2 and rep.alignment_overlap == 1.0 and rep.alignment_merged_draws == 0.0
    assert rep["n_occupied"].converged and "constant" in rep["n_occupied"].note
    for name in ("nu[0]", "nu[1]", "kappa[0]", "kappa[1]", "mu", "lam", "log_joint"):
        assert rep[name].converged and rep[name].rhat < 1.01, rep[name]
    assert float(az.rhat(idata.posterior[["nu"]])["nu"].max()) > 1.5  # what the alignment saves us from
    assert "not recorded" in rep.report_path.read_text()
