"""Simulation-based calibration (Talts et al. 2018) of the full ReSCAM+O Gibbs/MH kernel
(``ReSCAMOGibbs``), in the style of test_sbc.py.

Problem: N = 20 scenes, J = 3 candidates, T = 4 words, vocabulary 6, S_max = 5, K = 3 object
categories, the paper's priors otherwise (CRP alpha = 1, alpha^O = 1, beta^O = 0.1). The main runs
learn omega (``priors.objects.omega = 1.0``: each omega_k ~ Dir(1, 1, 1)), so omega's conjugate draw
is checked too; one run uses the one-hot omega of section 6.1.

Role modes, and why the kernel has role-exchange moves: with three words every scene has exactly
one location, one object and one background word, and the three word distributions have the same
Dir(0.1) prior, so the posterior is (near-)symmetric under permuting the ROLES of the words (which
position is z^R / z^O / psi's, jointly with phi <-> phi^O <-> psi); exactly so when C and C^O are
constant. A sweep that redraws each scene's positions given phi, phi^O and psi stays in the role
assignment warm-up found. Without the moves of inference/role_moves.py (``inference.role_moves =
false``) the T = 3 SBC rejected on psi_0 (seed 0, fast size: chi2 = 35.0, p = 6e-5, a U-shaped
histogram [36, 17, 14, 16, 10, 13, 22, 15, 23, 34]; warm-up 1500 instead of 200: p = 1e-4, so not a
warm-up length problem), while the same chains started AT the true state gave uniform ranks: the
conditionals kept the posterior and the failure was mixing between role modes. The moves exchange
the roles of all scenes at once with phi, phi^O and psi summed out. With them the T = 3 run at the
slow size (1000 replications, seed 1; ``test_sbc_o_three_words``) passes: every statistic p >= 0.059
(kappa_c0). ``test_sbc_o_three_words_without_role_moves`` keeps the fast-size rejection as the
evidence of what the moves fix. At the fast size with the moves, seed 0 gave lam p = 2e-4 (hist
[16, 28, 15, 13, 27, 20, 14, 38, 12, 17]: jagged, not U-shaped; KS p = 0.48), seed 1 lam p = 0.015,
seed 2 every p >= 0.14, while at 1000 replications lam has p = 0.70: a false alarm of the kind the
1 % family level allows, and the reason the T = 3 check with the moves runs at the slow size only.
The main runs use T = 4 (two background words, as in Experiment II's utterances).

Data of each replication: every site and (x, w, o) from the prior with
``numpyro.infer.Predictive(rescam_o_model)`` (``category=None``, so the reference's recognition
result o_n ~ Mult(omega_{C^O_n}) is drawn). Then ``category`` [N, J]: the reference's entry
``category[n, pi_n] = o_n``, every other candidate a uniformly random category in 0..K-1,
independent of everything. That is exact for the model: ``rescam_o_model`` has no likelihood for the
other candidates' categories (eq. 17 names only the reference's), i.e. it treats them as a factor
that is a constant of the latents; generating them uniformly is the generative model whose joint is
``rescam_o_model``'s times K^-(J-1) per scene, so its posterior is the kernel's target. They are not
inert for the kernel: pi is summed over candidates, and each candidate j enters through
omega_{C^O_n}(category[n, j]) (steps 2-4 of conditionals_o), so a wrong candidate term would show.

Kernel: one chain of ``ReSCAMOGibbs`` per replication (all replications vmapped in one compiled
program, tests/_small_problems.make_sbc_runner): warm-up with kappa step adaptation, then L draws
kept every ``thin`` sweeps.

Statistics (invariant under relabelling the concepts AND the object categories, so label switching
cannot bias them; 13 with learned omega, 12 with one-hot): the 9 of test_sbc.py (mu, lam, nu[C[0]],
kappa[C[0]], phi[C[0], w_00], psi[0], same concept for scenes 0 and 1, number of occupied
concepts, log joint - here of ``rescam_o_model``, so every site and o enter it), plus nu^O[C^O_0];
phi^O[C^O_0, w_{0, z^O_0}] (the object-word probability of scene 0's object word, which also
depends on the position z^O_0); whether scenes 0 and 1 share an object category; and, with learned
omega, omega[C^O_0, o_0] with o_0 = category[0, pi_0] (relabelling the categories permutes omega's
rows, not the observed columns). Discrete statistics get uniformly random tie-breaking, which keeps
the rank exactly uniform on {0..L}.

Test: chi-square of the binned ranks of each statistic at level 0.01 / (number of statistics)
(Bonferroni: family-wise false-alarm rate <= 0.01 for a correct kernel, whatever the dependence
between statistics; the seeds are fixed so the outcome is deterministic). Why this tolerance: the
rank of a correct sampler is exactly uniform (up to the residual autocorrelation below), so the
chi-square p-values are valid and the only false alarms are the 1% the family level allows; a level
set from a run's own p-values would be a tolerance fitted to the kernel under test. The bins (10 fast,
20 slow) hold 5 rank values each, so every bin expects 20 (fast) / 50 (slow) replications, far above
the ~5 the chi-square approximation needs. The KS p-value of the jittered ranks is reported too,
not asserted.

Thinning: draws every 10 sweeps (fast) / 20 sweeps (slow), after 200 / 300 warm-up sweeps, as in
test_sbc.py (there, thin 5 left a median lag-1 autocorrelation of 0.24 on n_occupied; thin 10 halved
it). Residual autocorrelation makes the draws slightly less than exchangeable with the truth, which
can only push the rank histogram towards a U shape (over-dispersed ranks at the ends).

Outcomes with the role-exchange moves (2026-12-21, 2 busy CPU cores; statistic with the smallest
p): fast, learned omega, seed 0: all p >= 0.024 (n_occupied), about 35-100 s with compilation;
one-hot omega, seed 0: all p >= 0.069 (n_occupied). The per-statistic level is 7.7e-4 (8.3e-4 with
one-hot omega). Before the moves the same fast runs gave all p >= 0.05
(phi_c0_w00) and >= 0.036 (nu_O_c0), with the edge bins of psi_0 and phi_c0_w00 sometimes a little
high (e.g. 26 and 34 against 20 expected): the role modes, which the slow size then showed.

The slow size (1000 replications, seed 1) showed the same limit at T = 4 before the moves: it
rejected on phi_c0_w00 (chi2 = 58.1, p = 3e-5; hist [77, 44, 51, ..., 48, 81]: a U, the edge bins
1.6x the 50 expected), every other statistic p >= 0.05. The chains with edge ranks held the
location and object (or a background) roles exchanged (their z on the true z^O in 36 % of scenes,
against 23 % for the others), and the same replications started at their true sites
(``test_sbc_o_slow_from_truth``) were uniform in all 13 statistics. With the role-exchange moves
``test_sbc_o_slow`` passes: every statistic p >= 0.053 (psi_0; phi_c0_w00 p = 0.34, hist
[63, 59, 43, ..., 41, 63]; level 7.7e-4), 430 s on 2 busy cores (2026-12-21), and the from-truth run
every p >= 0.015. The from-truth run stays: it checks the
conditionals at the power of 1000 replications whatever the mixing between modes.

Power: ``test_sbc_o_detects_wrong_prior_in_kernel`` (slow) runs the fast-size test with the kernel
given beta^O or alpha^O wrong by a factor 2 and asserts rejection;
``test_sbc_o_from_truth_detects_wrong_prior_in_kernel`` does the same for the from-truth check.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rescam.jaxsetup import configure_jax

configure_jax()

from rescam.inference.kernel_o import ReSCAMOGibbs  # noqa: E402
from rescam.models.rescam import Hyper  # noqa: E402
from rescam.models.rescam_o import SITES_O, omega_learned, rescam_o_model  # noqa: E402

from _small_problems import (  # noqa: E402
    assert_calibrated,
    finish_sbc,
    default_statistics,
    format_report,
    full_masks,
    make_sbc_runner,
    simulate_prior,
    small_config,
    true_statistics,
)

N, J, T, V, S, K = 20, 3, 4, 6, 5, 3
FAMILY_LEVEL = 0.01

FAST = dict(reps=200, warmup=200, draws=49, thin=10, bins=10)
SLOW = dict(reps=1000, warmup=300, draws=99, thin=20, bins=20)


def sbc_o_config(omega=1.0, **overrides):
    return small_config(**{"model.s_max": S, "priors.objects.categories": K, "priors.objects.omega": omega,
                           **overrides})


def object_statistics(sites: dict, log_joint_value, data: dict, hyper: Hyper) -> dict:
    """test_sbc.py's statistics plus the object ones (module docstring); one replication, jnp."""
    out = default_statistics(sites, log_joint_value, data, hyper)
    c_o = sites["C_O"]
    k0 = c_o[0]
    w_obj0 = data["w"][0, sites["z_O"][0]]  # T > 1 words, so z^O_0 != z_0: a real object word
    out.update(
        nu_O_c0=sites["nu_O"][k0],
        phi_O_c0_wo0=sites["phi_O"][k0, w_obj0],
        same_O_01=(c_o[0] == c_o[1]).astype(jnp.float32),
    )
    if omega_learned(hyper):
        o0 = data["category"][0, sites["pi"][0]]
        out["omega_c0_o0"] = sites["omega"][k0, o0]
    return out


def simulate(key, hyper: Hyper, cm, wm, reps: int, seed: int):
    """Prior draws of every site and (x, w, o), plus ``category`` [R, N, J] (module docstring)."""
    prior = simulate_prior(key, hyper, cm, wm, reps, model=rescam_o_model)
    rng = np.random.default_rng([seed, 7])
    category = rng.integers(0, K, size=(reps, N, J)).astype(np.int32)
    np.put_along_axis(category, prior["pi"][..., None].astype(np.int64), prior["o"][..., None].astype(np.int32),
                      axis=2)
    prior["category"] = category
    return prior


def run_sbc_o(size: dict, sim_cfg=None, kernel_cfg=None, seed: int = 0, skip=(), t: int = T,
              from_truth: bool = False):
    """SBC of ReSCAMOGibbs: simulate with ``sim_cfg``, run the kernel with ``kernel_cfg`` (default: the
    same), on utterances of ``t`` words (``t=3`` reproduces the role-mode failure of the module
    docstring); ``from_truth`` starts every chain at its replication's true sites (give a size with
    ``warmup = 0``: make_sbc_runner). Returns (results, seconds, mean kappa acceptance)."""
    sim_cfg = sim_cfg or sbc_o_config()
    kernel_cfg = kernel_cfg or sim_cfg
    sim_hyper, kernel_hyper = Hyper(sim_cfg, V), Hyper(kernel_cfg, V)
    latents = tuple(k for k in SITES_O if k != "omega" or omega_learned(sim_hyper))
    cm, wm = full_masks(N, J, t)
    t0 = time.time()
    k_sim, k_run = jax.random.split(jax.random.PRNGKey(seed))
    prior = simulate(k_sim, sim_hyper, cm, wm, size["reps"], seed)
    true = true_statistics(prior, sim_hyper, cm, wm, model=rescam_o_model, latents=latents, extra=("category",),
                           statistics=object_statistics)
    runner = make_sbc_runner(ReSCAMOGibbs(), kernel_hyper, cm, wm, size["warmup"], size["draws"], size["thin"],
                             extra=("category",), statistics=object_statistics, from_truth=from_truth)
    start = ({k: jnp.asarray(prior[k]) for k in latents},) if from_truth else ()
    out = runner(jax.random.split(k_run, size["reps"]), prior["x"], prior["w"], prior["category"], *start)
    results, acc = finish_sbc(true, out, size, seed, skip)
    return results, time.time() - t0, acc


def _assert_calibrated(results, seconds, acc, label):
    assert_calibrated(results, seconds, acc, "ReSCAM+O " + label, FAMILY_LEVEL)


def test_sbc_o_fast():
    """Learned omega. 200 replications, 49 draws (thin 10 after 200 warm-up sweeps), 10 bins of 5
    ranks: expected 20 per bin. Chi-square at 0.01/13 per statistic."""
    results, seconds, acc = run_sbc_o(FAST, seed=0)
    _assert_calibrated(results, seconds, acc, "fast, learned omega")


@pytest.mark.slow
def test_sbc_o_one_hot():
    """One-hot omega (section 6.1; C^O_n is then fixed by the reference's recognised category), fast
    size. Chi-square at 0.01/12 per statistic."""
    results, seconds, acc = run_sbc_o(FAST, sim_cfg=sbc_o_config(omega="one_hot"), seed=0)
    _assert_calibrated(results, seconds, acc, "fast, one-hot omega")


@pytest.mark.slow
def test_sbc_o_three_words():
    """T = 3 (one word per role), where the posterior is near-symmetric under exchanging the roles
    across scenes: calibrated only because the kernel's role-exchange moves cross between those
    modes (module docstring). Slow size (1000 replications, seed 1), learned omega, chi-square at
    0.01/13 per statistic."""
    results, seconds, acc = run_sbc_o(SLOW, seed=1, t=3)
    _assert_calibrated(results, seconds, acc, "slow, learned omega, three words")


@pytest.mark.slow
def test_sbc_o_three_words_without_role_moves():
    """The same run with ``inference.role_moves = false`` must reject (on psi_0, p = 6e-5 at seed 0):
    the evidence that the moves, not luck, make the T = 3 run pass."""
    cfg = sbc_o_config(**{"inference.role_moves": False})
    results, seconds, acc = run_sbc_o(FAST, sim_cfg=cfg, seed=0, t=3)
    level = FAMILY_LEVEL / len(results)
    print(f"\nSBC ReSCAM+O three words without role moves: {seconds:.0f}s\n" + format_report(results))
    assert min(r.pvalue for r in results) < level, "without role moves the T = 3 SBC no longer rejects"


@pytest.mark.slow
def test_sbc_o_slow():
    """Learned omega. 1000 replications, 99 draws (thin 20 after 300 warm-up sweeps), 20 bins of 5
    ranks: expected 50 per bin. Chi-square at 0.01/13 per statistic. Failed on phi_c0_w00 before the
    role-exchange moves (module docstring, 'The slow size')."""
    results, seconds, acc = run_sbc_o(SLOW, seed=1)
    _assert_calibrated(results, seconds, acc, "slow, learned omega")


SLOW_FROM_TRUTH = dict(SLOW, warmup=0)


@pytest.mark.slow
def test_sbc_o_slow_from_truth():
    """The slow size with every chain started at its replication's true sites and no warm-up (a fixed
    kernel started at a posterior draw; make_sbc_runner): a wrong conditional would drift away from
    the truth, while the role modes, which a chain started in the right one need not leave, do not
    enter. Chi-square at 0.01/13 per statistic."""
    results, seconds, acc = run_sbc_o(SLOW_FROM_TRUTH, seed=1, from_truth=True)
    _assert_calibrated(results, seconds, acc, "slow, learned omega, from the truth")


@pytest.mark.slow
def test_sbc_o_from_truth_detects_wrong_prior_in_kernel():
    """Started at the truth, a kernel with beta^O wrong by a factor 2 drifts to its own posterior
    within the draws, so the from-truth check can fail (fast size, no warm-up)."""
    sim_over, kernel_over = POWER_CASES["beta_O"]
    results, seconds, acc = run_sbc_o(dict(FAST, warmup=0), sim_cfg=sbc_o_config(**sim_over),
                                      kernel_cfg=sbc_o_config(**kernel_over), seed=0, skip=("log_joint",),
                                      from_truth=True)
    level = FAMILY_LEVEL / len(results)
    print(f"\nSBC ReSCAM+O from the truth, power check beta_O: {seconds:.0f}s\n" + format_report(results))
    assert min(r.pvalue for r in results) < level, "the from-truth SBC failed to detect a wrong object prior"


# ------------------------------------------------------------------------------------------------
# power: a kernel with a wrong object prior must fail the same test
# ------------------------------------------------------------------------------------------------
POWER_CASES = {
    # beta^O = 0.2 in the kernel, data from 0.1 (a factor 2): the 20 object words spread over
    # K x V = 18 cells, so the prior carries much of phi^O's posterior. Seed 0: phi_O_c0_wo0
    # chi2 = 96.1 (p ~ 1e-16; 83.9 before the role-exchange moves); with beta^O = 0.5, chi2 = 471.
    "beta_O": ({}, {"priors.objects.beta_O": 0.2}),
    # alpha^O = 2 in the kernel, data from 1: nu^O | C^O ~ Dir(alpha^O + counts of 20 scenes). Seed 0:
    # nu_O_c0 chi2 = 58.9 (p ~ 2e-9; 47.2 before the role-exchange moves); with alpha^O = 4, chi2 = 185.
    "alpha_O": ({}, {"priors.objects.alpha_O": 2.0}),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(POWER_CASES))
def test_sbc_o_detects_wrong_prior_in_kernel(case):
    """The fast-size SBC must reject (some statistic below the Bonferroni level) when the kernel's
    object prior differs from the simulator's. log_joint is left out: with a different hyperparameter
    it is a different function, so its rank would reject trivially."""
    sim_over, kernel_over = POWER_CASES[case]
    results, seconds, acc = run_sbc_o(FAST, sim_cfg=sbc_o_config(**sim_over), kernel_cfg=sbc_o_config(**kernel_over),
                                      seed=0, skip=("log_joint",))
    level = FAMILY_LEVEL / len(results)
    print(f"\nSBC ReSCAM+O power check {case}: {seconds:.0f}s\n" + format_report(results))
    assert min(r.pvalue for r in results) < level, "SBC failed to detect a wrong object prior in the kernel"
