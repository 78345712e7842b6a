"""Simulation-based calibration (Talts et al. 2018) of the full ReSCAM Gibbs/MH kernel.

Problem: N = 30 scenes, J = 3 candidates, T = 3 words, vocabulary 6, S_max = 6, the paper's priors
(CRP alpha = 1). Each replication draws every site and (x, w) from the prior with
``numpyro.infer.Predictive(rescam_model)`` (the truncated CRP's ``sample`` is exact: before it was,
this SBC rejected on ``n_occupied``, p ~ 2e-4 at 1000 replications). Then one chain of ``ReSCAMGibbs`` per
replication (all replications vmapped in one compiled program): warm-up with kappa step adaptation,
then L draws kept every ``thin`` sweeps.

Statistics (label-invariant functions of the state, so label switching cannot bias them): mu, lam,
nu and kappa of the concept of scene 0 (nu[C[0]], kappa[C[0]]), phi[C[0], w_00], psi[0], whether
scenes 0 and 1 share a concept, the number of occupied concepts, and the log joint density. Discrete
statistics get uniformly random tie-breaking, which keeps the rank exactly uniform on {0..L}.

Test: chi-square of the binned ranks for each statistic at level 0.01 / 9 (Bonferroni over the 9
statistics: family-wise false-alarm rate <= 0.01 for a correct kernel; the seeds are fixed so the
outcome is deterministic). The KS p-value of the jittered ranks is reported too, not asserted.

Thinning: draws every 10 sweeps (fast) / 20 sweeps (slow). At thin 5 the median lag-1
autocorrelation of the kept draws was 0.02 for the continuous statistics but 0.24 for n_occupied
(p90 0.43); thin 10 halves that. Residual autocorrelation makes the draws slightly less than
exchangeable with the truth, which can only push the rank histogram towards a U shape; the test
passes with margin, so it is not masking anything at these sizes.

Power: ``test_sbc_detects_wrong_prior_in_kernel`` (slow) runs the same test with the kernel given
a wrong hyperparameter and asserts rejection.
"""

from __future__ import annotations

import time

import jax
import pytest

from rescam.jaxsetup import configure_jax

configure_jax()

from rescam.inference.kernel import ReSCAMGibbs  # noqa: E402
from rescam.models.rescam import Hyper  # noqa: E402

from _small_problems import (  # noqa: E402
    assert_calibrated,
    finish_sbc,
    format_report,
    full_masks,
    make_sbc_runner,
    simulate_prior,
    small_config,
    true_statistics,
)

N, J, T, V, S = 30, 3, 3, 6, 6
FAMILY_LEVEL = 0.01

FAST = dict(reps=200, warmup=200, draws=49, thin=10, bins=10)
SLOW = dict(reps=1000, warmup=300, draws=99, thin=20, bins=20)


def sbc_config(**overrides):
    return small_config(**{"model.s_max": S, **overrides})


def run_sbc(size: dict, sim_cfg=None, kernel_cfg=None, seed: int = 0, skip=()):
    """SBC of ReSCAMGibbs: simulate with ``sim_cfg``, run the kernel with ``kernel_cfg`` (default: the
    same). Returns (results, seconds, mean kappa acceptance)."""
    sim_cfg = sim_cfg or sbc_config()
    kernel_cfg = kernel_cfg or sim_cfg
    sim_hyper, kernel_hyper = Hyper(sim_cfg, V), Hyper(kernel_cfg, V)
    cm, wm = full_masks(N, J, T)
    t0 = time.time()
    k_sim, k_run = jax.random.split(jax.random.PRNGKey(seed))
    prior = simulate_prior(k_sim, sim_hyper, cm, wm, size["reps"])
    true = true_statistics(prior, sim_hyper, cm, wm)
    runner = make_sbc_runner(ReSCAMGibbs(), kernel_hyper, cm, wm, size["warmup"], size["draws"], size["thin"])
    out = runner(jax.random.split(k_run, size["reps"]), prior["x"], prior["w"])
    results, acc = finish_sbc(true, out, size, seed, skip)
    return results, time.time() - t0, acc


def _assert_calibrated(results, seconds, acc, label):
    assert_calibrated(results, seconds, acc, "" + label, FAMILY_LEVEL)


def test_sbc_fast():
    """200 replications, 49 draws (thin 10 after 200 warm-up sweeps), 10 bins of 5 ranks: expected
    20 per bin. Chi-square at 0.01/9 per statistic."""
    results, seconds, acc = run_sbc(FAST, seed=0)
    _assert_calibrated(results, seconds, acc, "fast")


@pytest.mark.slow
def test_sbc_slow():
    """1000 replications, 99 draws (thin 20 after 300 warm-up sweeps), 20 bins of 5 ranks: expected
    50 per bin. Chi-square at 0.01/9 per statistic."""
    results, seconds, acc = run_sbc(SLOW, seed=1)
    _assert_calibrated(results, seconds, acc, "slow")


# ------------------------------------------------------------------------------------------------
# power: a kernel with a wrong prior must fail the same test
# ------------------------------------------------------------------------------------------------
POWER_CASES = {
    # mu0 = 0.5 in the kernel, data from mu0 = 0. With lambda0 = 10 the prior carries weight
    # 10 / (10 + 30) on the posterior mean of mu, so the kernel's posterior is shifted by 0.125, about
    # 0.8 sqrt(lam) posterior sd. (With the paper's lambda0 = 1 the same mu0 error moves the posterior
    # mean by 0.5 / 31 = 0.016, ~0.09 sd: 1000 replications gave mu p = 0.045 (chi-square),
    # 0.0014 (KS) - below what a Bonferroni-corrected SBC of this size resolves.)
    "mu0": ({"priors.distance.lambda0": 10.0}, {"priors.distance.lambda0": 10.0, "priors.distance.mu0": 0.5}),
    # kappa ~ logN(2.7, 0.3) in the kernel vs logN(3.0, 0.3): a one-prior-sd error, paper priors otherwise.
    "kappa_loc": ({}, {"priors.kappa.loc": 2.7}),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(POWER_CASES))
def test_sbc_detects_wrong_prior_in_kernel(case):
    """The fast-size SBC must reject (some statistic below the Bonferroni level) when the kernel's prior
    differs from the simulator's. log_joint is left out: with a different hyperparameter it is a
    different function, so its rank would reject trivially."""
    sim_over, kernel_over = POWER_CASES[case]
    results, seconds, acc = run_sbc(
        FAST, sim_cfg=sbc_config(**sim_over), kernel_cfg=sbc_config(**kernel_over), seed=0, skip=("log_joint",)
    )
    level = FAMILY_LEVEL / len(results)
    print(f"\nSBC power check {case}: {seconds:.0f}s\n" + format_report(results))
    assert min(r.pvalue for r in results) < level, "SBC failed to detect a wrong prior in the kernel"


@pytest.mark.slow
def test_sbc_control_for_power_problem():
    """Control for the mu0 power case: on its problem (lambda0 = 10) the correct kernel passes, so the
    rejection there is caused by the wrong mu0 and nothing else."""
    cfg = sbc_config(**POWER_CASES["mu0"][0])
    results, seconds, acc = run_sbc(FAST, sim_cfg=cfg, kernel_cfg=cfg, seed=0)
    _assert_calibrated(results, seconds, acc, "control lambda0=10")
