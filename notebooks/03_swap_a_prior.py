# %% [markdown]
# # Swapping a prior through config, and comparing the fits
#
# A jupytext "percent" notebook; `tests/test_notebooks.py` executes it top to bottom. No code
# changes between the runs: each is the same `learn` call, given a different TOML file from
# `configs/`.
#
# - `default.toml`: the paper's priors (section 5.1).
# - `kappa_gamma.toml`: a Gamma(4, 0.2) prior on each concept's concentration kappa (eq. 6),
#   instead of log-normal(3, 0.3).
# - `strong_distance_prior.toml`: an informative Normal-Gamma prior on the distance (eqs. 3-4).
#
# The chains are short so that the notebook runs in about a minute; use the defaults
# (burn-in 50, 100 samples, Table 8) for real comparisons.

# %%
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rescam.config import load_config  # noqa: E402
from rescam.jaxsetup import configure_jax  # noqa: E402
from rescam.learn import learn  # noqa: E402
from rescam.scenes import simulate_experiment1  # noqa: E402

configure_jax()
CONFIGS = Path(__file__).resolve().parent.parent / "configs" if "__file__" in globals() else Path("../configs")
short = {"inference.num_warmup": 30, "inference.num_samples": 40, "inference.num_chains": 2}
scenes = simulate_experiment1(3, seed=2)

# %%
results = {}
for name in ("default", "kappa_gamma", "strong_distance_prior"):
    cfg = load_config(CONFIGS / f"{name}.toml", short)
    results[name] = learn(scenes, cfg, seed=3)
    m = results[name].metrics
    print(f"{name:>22}: ARI {m['ari']:.3f}, reference acc. {m['reference_accuracy']:.3f}, "
          f"{m['n_concepts']} concepts, PAR {m['par']:.2f}")

# %% [markdown]
# ## What changed: the posterior of kappa and of the distance sd
# The kappa prior moves the concentration of the learned concepts (the data hold 19 scenes per
# concept, so the prior still shows). The distance prior narrows the distance posterior.

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
for name, res in results.items():
    post = res.idata.posterior
    kappa = post["kappa"].values.reshape(-1, post["kappa"].shape[-1])
    counts = np.bincount(post["C"].values.reshape(-1), minlength=kappa.shape[1])
    busiest = np.argsort(counts)[::-1][:4]
    axes[0].hist(kappa[:, busiest].ravel(), bins=40, alpha=0.5, density=True, label=name)
    sd = 1.0 / np.sqrt(post["lam"].values.ravel())
    axes[1].hist(sd, bins=40, alpha=0.5, density=True, label=name)
axes[0].set_xlabel("kappa of the four busiest concept slots")
axes[1].set_xlabel("distance sd = 1/sqrt(lam) [m]")
axes[0].legend(fontsize=7)
fig.tight_layout()

# %%
summary = {name: {"kappa_median": float(np.median(r.idata.posterior["kappa"].values)),
                  "distance_sd_median": float(np.median(1 / np.sqrt(r.idata.posterior["lam"].values)))}
           for name, r in results.items()}
print(summary)
