# %% [markdown]
# # ReSCAM+O: object words as clues to the reference object (section 4, eqs. 17-23, 25)
#
# A jupytext "percent" notebook; `tests/test_notebooks.py` executes it top to bottom.
#
# With many candidate reference objects, ReSCAM cannot tell which one the speaker meant.
# ReSCAM+O also learns the object words ('terebi', 'seNpuuki', ...) and ties them to the objects'
# recognised categories, so the word 'terebi' in an utterance points at the TV among the
# candidates. Here both models learn one Experiment II data set (J = 10) with the words given
# (TRUEWORDS, so that the lexicon is not in the way), and we compare how well they find the
# reference objects. Algorithm 1 with object words is `rescam learn --method rescam+o`, and the
# grid is `rescam experiment configs/experiment2.toml` (docs/rescam_o.md).
#
# The chains are short (burn-in 30, 60 samples, 2 chains) so that the notebook runs in one to two
# minutes (a first run also compiles the sampler for its array shapes).

# %%
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rescam.config import load_config  # noqa: E402
from rescam.inference.estimate import describe_object  # noqa: E402
from rescam.jaxsetup import configure_jax  # noqa: E402
from rescam.learn import learn  # noqa: E402
from rescam.scenes import simulate_experiment2  # noqa: E402

configure_jax()
cfg = load_config(None, {"inference.num_warmup": 30, "inference.num_samples": 60, "inference.num_chains": 2})
scenes = simulate_experiment2(10, seed=7)
sc = scenes.scenes[0]
print(sc.utterance.transcript, "| reference", sc.truth.reference, "| categories",
      [c.category for c in sc.candidates])

# %% [markdown]
# ## The same data, two models
# `objects=True` learns with the ReSCAM+O model: the candidates' categories O_nj, the object
# word position z^O_n (never the location word's, z^O != z^R), C^O_n, nu^O, phi^O and omega.

# %%
fits = {"ReSCAM": learn(scenes, cfg, seed=1), "ReSCAM+O": learn(scenes, cfg, seed=1, objects=True)}
for name, res in fits.items():
    m = res.metrics
    extra = f", object words {m['object_words']}, object PAR {m['object_par']:.3f}" if "object_words" in m else ""
    print(f"{name:>8}: ARI {m['ari']:.3f}, reference acc. {m['reference_accuracy']:.3f}, "
          f"{m['n_concepts']} concepts{extra}")

# %% [markdown]
# ## Eq. (25): which word names a recognised object
# p(w | O = o) sums over the object categories k; with the one-hot omega of section 6.1 the
# table's rows are the five categories in the data's order (terebi, seNpuuki, sukuriiN, tsukue,
# pasokoN).

# %%
est = fits["ReSCAM+O"].estimate
print("object word per recognised category:", describe_object(est, range(est.object_table.shape[0])))
top = np.argsort(est.object_table, axis=1)[:, ::-1][:, :3]
for o, row in enumerate(top):
    print(f"category {o}: " + ", ".join(f"{est.vocab[i]} {est.object_table[o, i]:.2f}" for i in row))

# %% [markdown]
# ## Where the reference estimates differ
# Per scene, whether each model's posterior mode of pi_n is the true reference. The scenes that
# ReSCAM+O gets right and ReSCAM does not are those where the angle alone fits several
# candidates and the object word decides.

# %%
truth = np.array([s.truth.reference for s in scenes.scenes])
hit = {name: res.estimate.reference == truth for name, res in fits.items()}
both, only_o, only_r = (hit["ReSCAM"] & hit["ReSCAM+O"]).sum(), (~hit["ReSCAM"] & hit["ReSCAM+O"]).sum(), \
    (hit["ReSCAM"] & ~hit["ReSCAM+O"]).sum()
print(f"both right {both}, only ReSCAM+O {only_o}, only ReSCAM {only_r}, of {len(truth)} scenes")
fig, ax = plt.subplots(figsize=(4, 3))
ax.bar(list(hit), [h.mean() for h in hit.values()])
ax.set_ylabel("reference accuracy")
ax.set_title("Experiment II, J = 10, words given")
fig.tight_layout()
fig.savefig(Path(tempfile.gettempdir()) / "rescam_o_reference_accuracy.png")
assert fits["ReSCAM+O"].metrics["object_words"] is not None
