# %% [markdown]
# # ReSCAM: the generative model and TRUEWORDS learning
#
# A jupytext "percent" notebook (open it in Jupyter with jupytext, or run it as a script). It draws
# prior-predictive scenes from the NumPyro model (eqs. 1-14), then learns Experiment I (J=3) with the
# words given and looks at the posterior. `tests/test_notebooks.py` executes it top to bottom.

# %%
import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpyro.infer import Predictive  # noqa: E402

from rescam.config import load_config  # noqa: E402
from rescam.jaxsetup import configure_jax  # noqa: E402
from rescam.learn import learn  # noqa: E402
from rescam.models.rescam import Hyper, rescam_model  # noqa: E402
from rescam.scenes import simulate_experiment1  # noqa: E402

configure_jax()

# %% [markdown]
# ## Prior predictive: scenes the model believes in before seeing data
# `numpyro.infer.Predictive` on `rescam_model` with no observations. Each draw is a whole world:
# the concepts (nu, kappa), the distance distribution (mu, lam), a partition C, the references pi and
# the words.

# %%
cfg = load_config()
n, j, t, v = 40, 3, 3, 8
prior = Predictive(rescam_model, num_samples=4)(
    jax.random.PRNGKey(0), cand_mask=jnp.ones((n, j), bool), word_mask=jnp.ones((n, t), bool),
    hyper=Hyper(cfg, v),
)
fig, axes = plt.subplots(1, 4, figsize=(12, 3))
for k, ax in enumerate(axes):
    x = np.asarray(prior["x"][k])
    ref = np.asarray(prior["pi"][k])
    d, a = x[np.arange(n), ref, 0], x[np.arange(n), ref, 1]
    ax.scatter(-d * np.sin(a), d * np.cos(a), c=np.asarray(prior["C"][k]), cmap="tab10", s=8)
    ax.set_title(f"draw {k}: {len(set(np.asarray(prior['C'][k]).tolist()))} concepts")
    ax.set_aspect("equal")
fig.savefig("/tmp/rescam_prior_predictive.png")
print("prior draws of mu:", np.round(np.asarray(prior["mu"]), 2))

# %% [markdown]
# ## Learning Experiment I with true words
# Short chains keep the notebook quick; the paper's Table 8 uses burn-in 50 and 100 iterations.

# %%
scenes = simulate_experiment1(n_candidates=3, seed=2)
short = load_config(overrides={"inference.num_warmup": 15, "inference.num_samples": 15,
                               "inference.num_chains": 2})
result = learn(scenes, short, seed=4)
m = result.metrics
print({k: m[k] for k in ("ari", "reference_accuracy", "par", "par_oracle", "n_concepts")})
for word, angle, kappa in zip(m["location_words"], m["mean_angles_deg"], m["kappa"]):
    print(f"{word:>8}: mean angle {angle:6.1f} deg, kappa {kappa:5.1f}")

# %% [markdown]
# ## Convergence of the permutation-invariant quantities (ArviZ)

# %%
import arviz as az  # noqa: E402

print(result.diagnostics["mu"], result.diagnostics["n_occupied"])
az.plot_trace(result.idata, var_names=["mu", "lam"])
plt.savefig("/tmp/rescam_trace.png")
assert m["n_concepts"] >= 1
