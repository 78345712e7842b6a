"""Every full conditional of ``rescam.inference.conditionals`` against the model's joint density.

Deterministic checks compare the Gibbs probabilities with normalised exp of differences of
``numpyro.infer.util.log_density(rescam_model, ...)`` evaluated at each alternative value
(float32 throughout; agreement to 1e-4 in probability). Stochastic checks use a fixed seed and
n = 20000 independent draws; their tolerance is 5 Monte Carlo standard errors (MCSE = sample sd /
sqrt(n) for a mean; the delta-method sd of the squared deviations / sqrt(n) for a variance), so a
correct sampler fails a given check with probability ~6e-7 (normal approximation, CLT holds at
n = 20000 for these bounded or light-tailed quantities), and the seed is fixed anyway. Frequencies
of categorical draws are tested with a chi-square at level 0.001.

The closed-form posteriors the moment checks use are themselves checked against the joint first
(their log densities differ from the log joint by a constant), so the chain of evidence is
joint -> closed form -> draws.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.scipy.special import logsumexp
from scipy import integrate, special, stats

from rescam.jaxsetup import configure_jax

configure_jax()

from rescam.config import VonMisesPrior  # noqa: E402
from rescam.inference import conditionals as cond  # noqa: E402
from rescam.models.rescam import Hyper  # noqa: E402

from _small_problems import LATENTS, chi2_gof, log_joint, partition_hyper  # noqa: E402

N, J, T, V, S = 5, 3, 3, 4, 3
E_MAX = 5.0
NDRAW = 20000
Z_TOL = 5.0  # tolerance in MCSE units for moment checks
CHI2_LEVEL = 1e-3
CHUNK = 256  # fixed batch of the vmapped log joint, so it compiles once per Hyper


# ------------------------------------------------------------------------------------------------
# fixtures
# ------------------------------------------------------------------------------------------------
def _hyper(family: str) -> Hyper:
    return partition_hyper(family, S, V, alpha=1.3, concentration=0.7,
                           **{"model.distractor_max_distance": E_MAX})


@pytest.fixture(scope="module")
def problem():
    """Random small data and random sites. Scene 1 has a candidate beyond e (it must be the reference),
    scene 2 has a padded candidate and a padded word position."""
    rng = np.random.default_rng(12345)
    cand_mask = np.ones((N, J), bool)
    word_mask = np.ones((N, T), bool)
    cand_mask[2, 2] = False
    word_mask[2, 2] = False
    dist_ = rng.uniform(0.2, E_MAX - 0.2, (N, J))
    dist_[1, 0] = E_MAX + 1.0
    ang = rng.uniform(0, 2 * np.pi, (N, J))
    dist_[~cand_mask] = 0.0
    ang[~cand_mask] = 0.0
    x = np.stack([dist_, ang], -1).astype(np.float32)
    w = rng.integers(0, V, (N, T)).astype(np.int32)
    w[~word_mask] = 0
    sites = dict(
        mu=np.float32(1.7),
        lam=np.float32(0.8),
        nu=rng.uniform(-np.pi, np.pi, S).astype(np.float32),
        kappa=np.array([2.0, 5.0, 0.7], np.float32),
        phi=rng.dirichlet(np.ones(V), S).astype(np.float32),
        psi=rng.dirichlet(np.ones(V)).astype(np.float32),
        C=np.array([0, 1, 2, 0, 1], np.int32),
        pi=np.array([1, 0, 1, 2, 0], np.int32),
        z=np.array([0, 2, 1, 1, 2], np.int32),
    )
    data = cond.Data(
        distance=jnp.asarray(x[..., 0]),
        angle=jnp.asarray(x[..., 1]),
        cand_mask=jnp.asarray(cand_mask),
        words=jnp.asarray(w),
        word_mask=jnp.asarray(word_mask),
    )
    return dict(x=x, w=w, cand_mask=cand_mask, word_mask=word_mask, sites=sites, data=data)


_LJ_CACHE: dict = {}


def batched_log_joint(problem, hyper: Hyper, site_list: list[dict]) -> np.ndarray:
    """log joint of ``rescam_model`` at each site dict (one compiled program per Hyper)."""
    if hyper not in _LJ_CACHE:
        x, w = jnp.asarray(problem["x"]), jnp.asarray(problem["w"])
        cm, wm = jnp.asarray(problem["cand_mask"]), jnp.asarray(problem["word_mask"])
        _LJ_CACHE[hyper] = jax.jit(jax.vmap(lambda s: log_joint(s, x, w, cm, wm, hyper)))
    f = _LJ_CACHE[hyper]
    out = []
    for i in range(0, len(site_list), CHUNK):
        chunk = site_list[i : i + CHUNK]
        chunk = chunk + [chunk[-1]] * (CHUNK - len(chunk))
        batch = {k: jnp.asarray(np.stack([s[k] for s in chunk])) for k in LATENTS}
        out.append(np.asarray(f(batch)))
    return np.concatenate(out)[: len(site_list)]


def with_(sites, **changes):
    new = {k: np.array(v, copy=True) for k, v in sites.items()}
    for k, (idx, val) in changes.items():
        if idx is None:
            new[k] = np.asarray(val, new[k].dtype)
        else:
            new[k][idx] = val
    return new


def normalise(logw):
    logw = np.asarray(logw, np.float64)
    if np.all(np.isneginf(logw)):
        raise AssertionError("all alternatives have zero probability")
    return np.exp(logw - special.logsumexp(logw))


def tables(problem, hyper, sites=None):
    s = problem["sites"] if sites is None else sites
    ref = cond.log_reference_table(problem["data"], s["mu"], s["lam"], s["nu"], s["kappa"], hyper.e)
    word = cond.log_word_table(problem["data"], s["phi"], s["psi"])
    return np.asarray(ref), np.asarray(word)


# ------------------------------------------------------------------------------------------------
# pi_n, z_n: categorical conditionals
# ------------------------------------------------------------------------------------------------
def test_reference_table_matches_joint(problem):
    """softmax_j log_reference_table[n, :, s] == p(pi_n = j | C_n = s, rest) from the log joint."""
    hyper = _hyper("crp")
    ref, _ = tables(problem, hyper)
    base = problem["sites"]
    variants, where = [], []
    for n in range(N):
        for s in range(S):
            for j in range(J):
                variants.append(with_(base, C=(n, s), pi=(n, j)))
                where.append((n, s, j))
    lj = batched_log_joint(problem, hyper, variants).reshape(N, S, J)
    for n in range(N):
        for s in range(S):
            p_joint = normalise(lj[n, s])
            p_table = normalise(ref[n, :, s])
            np.testing.assert_allclose(p_table, p_joint, atol=1e-4, err_msg=f"pi_{n} | C_{n}={s}")
    # structural facts: padded candidate and the 'other candidate beyond e' case have zero probability
    assert np.all(np.isneginf(ref[2, 2])), "padded candidate must have probability 0"
    assert np.all(np.isneginf(ref[1, 1:])) and np.all(np.isfinite(ref[1, 0])), "scene 1: only candidate 0 (beyond e)"


def test_concept_angle_loglik_matches_von_mises(problem):
    """The collapsed target of the nu move (pi summed out), which takes cos(theta - a) as
    cos theta cos a + sin theta sin a, against scipy's von Mises log density in float64: for every
    grid angle a and concept s, the sum over the scenes of s of logsumexp_j(rest + log vM). The
    angles include each scene's own candidate angles (theta = a, where the cosine is flattest) and
    kappa up to 50 (a cosine error of 1e-7 costs kappa * 1e-7 there). Tolerance 1e-4 absolute:
    float32 rounding of sums of <= 2 scenes' terms of size <= 60."""
    hyper = _hyper("crp")
    data, sites = problem["data"], problem["sites"]
    c = jnp.asarray(sites["C"])
    kappa = np.array([2.0, 50.0, 0.7], np.float32)
    angles = np.concatenate([np.linspace(-np.pi, np.pi, 7), problem["x"][:, :, 1].ravel()[:8]])
    angles = np.repeat(angles[:, None], S, axis=1).astype(np.float32)      # [M, S]
    rest = cond.log_candidate_rest(data, sites["mu"], sites["lam"], hyper.e)
    got = np.asarray(cond.concept_angle_loglik(data, rest, c, jnp.asarray(kappa), jnp.asarray(angles)))
    rest64, theta = np.asarray(rest, np.float64), problem["x"][:, :, 1].astype(np.float64)
    want = np.zeros_like(got, np.float64)
    for m in range(angles.shape[0]):
        for n in range(N):
            k = int(sites["C"][n])
            logpdf = stats.vonmises.logpdf(theta[n], kappa[k], loc=float(angles[m, k]))
            want[m, k] += special.logsumexp(rest64[n] + logpdf)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, want, atol=1e-4, rtol=0)


def test_word_table_matches_joint(problem):
    """softmax_i log_word_table[n, :, s] == p(z_n = i | C_n = s, rest) from the log joint."""
    hyper = _hyper("crp")
    _, word = tables(problem, hyper)
    base = problem["sites"]
    variants = [with_(base, C=(n, s), z=(n, i)) for n in range(N) for s in range(S) for i in range(T)]
    lj = batched_log_joint(problem, hyper, variants).reshape(N, S, T)
    for n in range(N):
        for s in range(S):
            np.testing.assert_allclose(
                normalise(word[n, :, s]), normalise(lj[n, s]), atol=1e-4, err_msg=f"z_{n} | C_{n}={s}"
            )
    assert np.all(np.isneginf(word[2, 2])), "padded word position must have probability 0"


def _check_c_conditional(problem, family, c_config):
    """p(C_n = s | C_-n, params, data) with pi_n, z_n summed out by enumeration over the log joint,
    against the crp_gibbs logits: prior seat weight given the counts of C_-n + marginal table."""
    hyper = _hyper(family)
    base = with_(problem["sites"], C=(None, np.array(c_config, np.int32)))
    ref, word = tables(problem, hyper, base)
    marginal = special.logsumexp(ref, axis=1) + special.logsumexp(word, axis=1)  # as update_discrete
    prior = hyper.partition_prior(N)
    variants = [
        with_(base, C=(n, s), pi=(n, j), z=(n, i))
        for n in range(N) for s in range(S) for j in range(J) for i in range(T)
    ]
    lj = batched_log_joint(problem, hyper, variants).reshape(N, S, J * T)
    lj_c = special.logsumexp(lj, axis=-1)  # [N, S]: pi_n, z_n summed out
    probs = []
    for n in range(N):
        counts = np.bincount(np.delete(base["C"], n), minlength=S)
        logits = np.asarray(prior.seat_log_weights(jnp.asarray(counts, jnp.int32))) + marginal[n]
        p_gibbs = normalise(logits)
        np.testing.assert_allclose(p_gibbs, normalise(lj_c[n]), atol=1e-4, err_msg=f"{family}: C_{n}, C={c_config}")
        probs.append(p_gibbs)
    return base, marginal, prior, probs


C_CONFIGS = ([0, 1, 2, 0, 1], [0, 0, 0, 0, 1], [2, 2, 2, 2, 2])


@pytest.mark.parametrize("family", ["crp", "dirichlet"])
def test_c_conditional_matches_joint(problem, family):
    """C_n's Gibbs weights (seat weights + marginal) == the joint with pi_n, z_n enumerated out, for
    configurations where C_-n fills all slots, leaves one or two empty."""
    for c in C_CONFIGS:
        _check_c_conditional(problem, family, c)


@pytest.mark.parametrize("family", ["crp", "dirichlet"])
def test_crp_gibbs_first_draw_frequencies(problem, family):
    """The first scene updated by ``crp_gibbs`` itself is distributed as its exact conditional
    (20000 independent keys; chi-square at level 0.001: fixed seed, the level only guards the
    one-in-a-thousand unlucky seed while any real error in the weights is far outside it)."""
    base, marginal, prior, probs = _check_c_conditional(problem, family, C_CONFIGS[0])
    keys = jax.random.split(jax.random.PRNGKey(7), NDRAW)
    draw = jax.jit(jax.vmap(lambda k: cond.crp_gibbs(k, jnp.asarray(base["C"]), jnp.asarray(marginal), prior)))
    c0 = np.asarray(draw(keys))[:, 0]
    res = chi2_gof(np.bincount(c0, minlength=S), probs[0])
    print(f"  crp_gibbs C_0 ({family}): chi2={res.statistic:.2f} dof={res.dof} p={res.pvalue:.3f}")
    assert res.pvalue > CHI2_LEVEL, res


def test_reference_and_word_draw_frequencies(problem):
    """draw_reference / draw_word_position sample from softmax of their tables at C (chi-square 0.001);
    impossible values (-inf) never appear."""
    hyper = _hyper("crp")
    ref, word = tables(problem, hyper)
    c = jnp.asarray(problem["sites"]["C"])
    keys = jax.random.split(jax.random.PRNGKey(3), NDRAW)
    pis = np.asarray(jax.jit(jax.vmap(lambda k: cond.draw_reference(k, jnp.asarray(ref), c)))(keys))
    zs = np.asarray(jax.jit(jax.vmap(lambda k: cond.draw_word_position(k, jnp.asarray(word), c)))(keys))
    for n in range(N):
        cn = int(c[n])
        for draws, table, size in ((pis, ref, J), (zs, word, T)):
            p = normalise(table[n, :, cn])
            counts = np.bincount(draws[:, n], minlength=size)
            assert np.all(counts[p == 0] == 0)
            if np.sum(p > 0) > 1:
                res = chi2_gof(counts[p > 0], p[p > 0])
                print(f"  scene {n} {'pi' if size == J and table is ref else 'z'}: p={res.pvalue:.3f}")
                assert res.pvalue > CHI2_LEVEL, (n, res)


# ------------------------------------------------------------------------------------------------
# helpers for the moment checks
# ------------------------------------------------------------------------------------------------
def assert_mean(draws, expected, what):
    draws = np.asarray(draws, np.float64)
    mcse = draws.std(ddof=1) / math.sqrt(draws.size)
    z = (draws.mean() - expected) / mcse
    print(f"  {what}: mean z={z:+.2f}")
    assert abs(z) < Z_TOL, f"{what}: mean {draws.mean():.5g} vs {expected:.5g}, z={z:.2f}"
    return z


def assert_var(draws, expected, what):
    draws = np.asarray(draws, np.float64)
    dev2 = (draws - draws.mean()) ** 2
    mcse = dev2.std(ddof=1) / math.sqrt(draws.size)
    z = (dev2.mean() - expected) / mcse
    print(f"  {what}: var z={z:+.2f}")
    assert abs(z) < Z_TOL, f"{what}: var {dev2.mean():.5g} vs {expected:.5g}, z={z:.2f}"
    return z


def assert_log_density_matches_joint(problem, hyper, site_values, closed_form_logpdf, what):
    """closed_form_logpdf(v) - log_joint(sites with v) is the same constant for every v."""
    lj = batched_log_joint(problem, hyper, [sv for sv, _ in site_values])
    cf = np.array([closed_form_logpdf(v) for _, v in site_values])
    diff = cf - lj
    np.testing.assert_allclose(diff - diff[0], 0.0, atol=2e-3, err_msg=what)


# ------------------------------------------------------------------------------------------------
# mu, lam: Normal-Gamma
# ------------------------------------------------------------------------------------------------
def _normal_gamma_posterior(d, pr):
    n, mean = d.size, d.mean()
    lam_n = pr.lambda0 + n
    mu_n = (pr.lambda0 * pr.mu0 + n * mean) / lam_n
    a_n = pr.a0 + n / 2
    b_n = pr.b0 + 0.5 * (np.sum((d - mean) ** 2) + pr.lambda0 * n * (mean - pr.mu0) ** 2 / lam_n)
    return mu_n, lam_n, a_n, b_n


def test_mu_lam_normal_gamma(problem):
    """draw_mu_lam: the closed-form Normal-Gamma posterior is the conditional of the joint (log density
    differences), and 20000 draws match its moments E/Var of mu (Student-t, 2 a_n > 4 dof) and lam
    (Gamma(a_n, b_n)) within 5 MCSE."""
    hyper = _hyper("crp")
    pr = hyper.cfg.priors.distance
    base = problem["sites"]
    d, _ = cond.reference_values(problem["data"], jnp.asarray(base["pi"]))
    d = np.asarray(d, np.float64)
    mu_n, lam_n, a_n, b_n = _normal_gamma_posterior(d, pr)

    def logpdf(v):
        mu, lam = v
        return stats.gamma.logpdf(lam, a_n, scale=1 / b_n) + stats.norm.logpdf(mu, mu_n, 1 / math.sqrt(lam_n * lam))

    grid = [(m, l) for m in (0.5, 1.5, 2.5) for l in (0.3, 1.0, 2.0)]
    sv = [(with_(base, mu=(None, m), lam=(None, l)), (m, l)) for m, l in grid]
    assert_log_density_matches_joint(problem, hyper, sv, logpdf, "Normal-Gamma vs joint")

    keys = jax.random.split(jax.random.PRNGKey(11), NDRAW)
    mu, lam = jax.jit(jax.vmap(lambda k: cond.draw_mu_lam(k, jnp.asarray(d, jnp.float32), pr)))(keys)
    mu, lam = np.asarray(mu), np.asarray(lam)
    assert a_n > 2
    assert_mean(mu, mu_n, "mu")
    assert_var(mu, b_n / ((a_n - 1) * lam_n), "mu")
    assert_mean(lam, a_n / b_n, "lam")
    assert_var(lam, a_n / b_n**2, "lam")


# ------------------------------------------------------------------------------------------------
# nu: von Mises
# ------------------------------------------------------------------------------------------------
def _vm_posterior(theta, kappa, pr):
    rx = pr.concentration * math.cos(pr.loc) + kappa * np.sum(np.cos(theta))
    ry = pr.concentration * math.sin(pr.loc) + kappa * np.sum(np.sin(theta))
    return math.atan2(ry, rx), math.hypot(rx, ry)


def _check_vm_moments(draws, loc, r, what):
    dev = np.asarray(draws, np.float64) - loc
    if r == 0:
        a1 = a2 = 0.0
    else:
        a1 = special.i1e(r) / special.i0e(r)
        a2 = special.ive(2, r) / special.i0e(r)
    assert_mean(np.cos(dev), a1, f"{what} E cos(nu - loc)")
    assert_mean(np.sin(dev), 0.0, f"{what} E sin(nu - loc)")
    assert_mean(np.cos(2 * dev), a2, f"{what} E cos 2(nu - loc)")


def test_nu_von_mises(problem):
    """draw_nu: vM(atan2 R, |R|) is the conditional of the joint (log density differences over a grid
    of nu_s), and the draws' circular moments E cos(k(nu - loc)) = I_k(R)/I_0(R), E sin = 0 hold within
    5 MCSE, for occupied concepts and for an empty one (prior vM(nu0, kappa0))."""
    hyper = _hyper("crp")
    pr = hyper.cfg.priors.nu
    base = problem["sites"]
    c = np.array([0, 0, 1, 0, 1], np.int32)  # concept 2 empty
    base = with_(base, C=(None, c))
    _, theta = cond.reference_values(problem["data"], jnp.asarray(base["pi"]))
    theta = np.asarray(theta, np.float64)
    stats_ = cond.concept_angle_stats(jnp.asarray(c), jnp.asarray(theta, jnp.float32), S)
    kappa = base["kappa"]
    posts = [_vm_posterior(theta[c == s], float(kappa[s]), pr) for s in range(S)]
    for s, (loc, r) in enumerate(posts):
        grid = np.linspace(-3.0, 3.0, 7)
        sv = [(with_(base, nu=(s, g)), g) for g in grid]
        assert_log_density_matches_joint(
            problem, hyper, sv, lambda g, loc=loc, r=r: r * math.cos(g - loc), f"nu_{s} vs joint"
        )
    keys = jax.random.split(jax.random.PRNGKey(5), NDRAW)
    nus = np.asarray(jax.jit(jax.vmap(lambda k: cond.draw_nu(k, stats_, jnp.asarray(kappa), pr)))(keys))
    assert np.all((nus >= -np.pi) & (nus <= np.pi)), "nu must stay in the VonMises support [-pi, pi]"
    for s, (loc, r) in enumerate(posts):
        _check_vm_moments(nus[:, s], loc, r, f"nu_{s}")
    # kappa0 = 0 and an empty concept: the uniform circle
    flat = VonMisesPrior(loc=0.0, concentration=0.0)
    nus0 = np.asarray(jax.jit(jax.vmap(lambda k: cond.draw_nu(k, stats_, jnp.asarray(kappa), flat)))(keys))
    _check_vm_moments(nus0[:, 2], 0.0, 0.0, "nu_2 (uniform)")
    assert_mean(nus0[:, 2], 0.0, "nu_2 (uniform) mean")


# ------------------------------------------------------------------------------------------------
# phi, psi: Dirichlet
# ------------------------------------------------------------------------------------------------
def _simplex64(p):
    p = np.asarray(p, np.float64)
    return p / p.sum()


def _check_dirichlet_moments(draws, alpha, what):
    a0 = alpha.sum()
    for k in range(alpha.size):
        mean = alpha[k] / a0
        assert_mean(draws[:, k], mean, f"{what}[{k}]")
        assert_var(draws[:, k], alpha[k] * (a0 - alpha[k]) / (a0**2 * (a0 + 1)), f"{what}[{k}]")


def test_phi_psi_dirichlet(problem):
    """draw_phi / draw_psi: Dir(beta + counts) (counts computed here by loops from C, z, w) is the
    conditional of the joint, and the draws' means and variances match within 5 MCSE."""
    hyper = _hyper("crp")
    pr = hyper.cfg.priors.words
    base = problem["sites"]
    w, wm = problem["w"], problem["word_mask"]
    c, z = base["C"], base["z"]
    loc_counts = np.zeros((S, V))
    other_counts = np.zeros(V)
    for n in range(N):
        for i in range(T):
            if not wm[n, i]:
                continue
            if i == z[n]:
                loc_counts[c[n], w[n, i]] += 1
            else:
                other_counts[w[n, i]] += 1
    alpha_phi = pr.beta_R + loc_counts
    alpha_psi = pr.beta_psi + other_counts
    rng = np.random.default_rng(0)
    cands = rng.dirichlet(np.ones(V), 6).astype(np.float32)
    for s in range(S):
        sv = [(with_(base, phi=(s, p)), p) for p in cands]
        assert_log_density_matches_joint(
            problem, hyper, sv, lambda p, s=s: stats.dirichlet.logpdf(_simplex64(p), alpha_phi[s]),
            f"phi_{s} vs joint",
        )
    sv = [(with_(base, psi=(None, p)), p) for p in cands]
    assert_log_density_matches_joint(
        problem, hyper, sv, lambda p: stats.dirichlet.logpdf(_simplex64(p), alpha_psi), "psi vs joint"
    )
    keys = jax.random.split(jax.random.PRNGKey(9), NDRAW)
    data = problem["data"]
    phis = np.asarray(jax.jit(jax.vmap(lambda k: cond.draw_phi(k, data, jnp.asarray(c), jnp.asarray(z), S, V, pr.beta_R)))(keys))
    psis = np.asarray(jax.jit(jax.vmap(lambda k: cond.draw_psi(k, data, jnp.asarray(z), pr.beta_psi, V)))(keys))
    for s in range(S):
        _check_dirichlet_moments(phis[:, s], alpha_phi[s], f"phi_{s}")
    _check_dirichlet_moments(psis, alpha_psi, "psi")


# ------------------------------------------------------------------------------------------------
# kappa: MH target and stationarity
# ------------------------------------------------------------------------------------------------
def _kappa_setup(problem):
    hyper = _hyper("crp")
    base = with_(problem["sites"], C=(None, np.array([0, 0, 1, 0, 1], np.int32)))  # concept 2 empty
    _, theta = cond.reference_values(problem["data"], jnp.asarray(base["pi"]))
    stats_ = cond.concept_angle_stats(jnp.asarray(base["C"]), theta, S)
    n_s, sc, ss_ = (np.asarray(a, np.float64) for a in stats_)
    nu = base["nu"].astype(np.float64)
    sum_cos_dev = sc * np.cos(nu) + ss_ * np.sin(nu)
    return hyper, base, stats_, n_s, sum_cos_dev


def test_kappa_log_target_matches_joint(problem):
    """kappa_log_target(log kappa) - [log joint(kappa) + log kappa] is constant in kappa_s: the MH
    target is the conditional density of log kappa_s (Jacobian d kappa / d log kappa = kappa)."""
    hyper, base, _, n_s, scd = _kappa_setup(problem)
    prior = hyper.kappa_prior()
    for s in range(S):
        grid = np.array([0.3, 1.0, 4.0, 15.0, 40.0], np.float32)
        lj = batched_log_joint(problem, hyper, [with_(base, kappa=(s, g)) for g in grid])
        tgt = np.asarray(cond.kappa_log_target(jnp.log(grid), n_s[s], scd[s], prior))
        diff = tgt - (lj + np.log(grid))
        np.testing.assert_allclose(diff - diff[0], 0.0, atol=2e-3, err_msg=f"kappa_{s}")


def _log_kappa_posterior_moments(n_s, scd, prior):
    """Mean and variance of log kappa under the exact conditional, by quadrature."""
    def logp(y):
        k = math.exp(y)
        return float(prior.log_prob(jnp.float32(k))) + y + k * scd - n_s * (math.log(special.i0e(k)) + k)

    ys = np.linspace(-4.0, 7.0, 4001)
    lp = np.array([logp(y) for y in ys])
    p = np.exp(lp - lp.max())
    z = integrate.trapezoid(p, ys)
    m = integrate.trapezoid(p * ys, ys) / z
    v = integrate.trapezoid(p * (ys - m) ** 2, ys) / z
    return m, v


def test_mh_kappa_stationary_moments(problem):
    """mh_kappa with 200 steps from a dispersed start (20000 independent runs) reproduces the mean and
    variance of log kappa_s under its exact conditional (quadrature) within 5 MCSE; the empty concept
    is an exact prior (log-normal) draw. 200 steps of a ~0.3-0.5-acceptance random walk on a
    unimodal 1-D target of sd < 1 leave a start-up bias far below the MCSE."""
    hyper, base, stats_, n_s, scd = _kappa_setup(problem)
    prior = hyper.kappa_prior()
    nu = jnp.asarray(base["nu"])
    keys = jax.random.split(jax.random.PRNGKey(21), NDRAW)
    k0 = np.exp(np.random.default_rng(1).uniform(0.0, 4.0, (NDRAW, S))).astype(np.float32)

    def run(key, kappa0):
        return cond.mh_kappa(key, kappa0, nu, stats_, prior, 0.5, 200)

    kap, info = jax.jit(jax.vmap(run))(keys, jnp.asarray(k0))
    lk = np.log(np.asarray(kap, np.float64))
    for s in range(S):
        if n_s[s] > 0:
            m, v = _log_kappa_posterior_moments(n_s[s], scd[s], prior)
        else:
            m, v = hyper.cfg.priors.kappa.loc, hyper.cfg.priors.kappa.scale**2
        assert_mean(lk[:, s], m, f"log kappa_{s}")
        assert_var(lk[:, s], v, f"log kappa_{s}")
    acc = float(np.mean(np.asarray(info.accept_prob)))
    assert 0.05 < acc < 0.95
