# %% [markdown]
# # Algorithm 1: watching the lexicon and the concepts evolve (section 3.3, Fig. 4)
#
# A jupytext "percent" notebook; `tests/test_notebooks.py` executes it top to bottom.
#
# `run_algorithm1` keeps one `Iteration` record per pass of the loop: the I^R of eq. (16) for
# every candidate list, the list it selected, that list's lexicon and per-scene location words,
# the concepts' words and angles, and the ARI of the selected list. This notebook runs ReSCAM
# (CLM+MI) on one Experiment I data set and reads those records.
#
# The run is cut down so that the notebook takes one to two minutes (a first run also compiles
# the sampler for its array shapes): 5 iterations instead of 20,
# 4 lists instead of 10, short segmentation runs and 2 chains in the final fit. Table 8's settings are
# the defaults of `configs/default.toml`; `rescam learn --method rescam` and the grid
# (`rescam experiment configs/experiment1.toml`) use them.

# %%
import tempfile
from collections import Counter
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rescam.config import load_config  # noqa: E402
from rescam.inference.iterative import METHODS, run_algorithm1  # noqa: E402
from rescam.jaxsetup import configure_jax  # noqa: E402
from rescam.scenes import simulate_experiment1  # noqa: E402

configure_jax()
short = {"iterative.iterations": 5, "segmentation.lists": 4, "segmentation.sweeps": 40,
         "segmentation.warm_sweeps": 5,
         "iterative.final_chains": 2}
cfg = load_config(None, short)
scenes = simulate_experiment1(3, seed=4)
true_words = [sc.truth.location_word for sc in scenes.scenes]
for name, meth in METHODS.items():
    print(f"{name:>9}: K lists + eq. (16) {meth.mutual_information!s:>5}, class 3-gram {meth.class_lm!s:>5}, "
          f"words given {meth.given_words!s:>5}, object words {meth.objects!s:>5}")

# %% [markdown]
# ## Run ReSCAM
# The methods of Table 9 (and ReSCAM+O) are switches of one loop, printed above.
# `rescam` segments K lists, selects one by eq. (16), and rebuilds a class 3-gram in which every
# scene's location word shares the class `<LOC>` (section 3.3.4); `baseline` would segment one
# list and rebuild a word 3-gram.

# %%
res = run_algorithm1(scenes, cfg, "rescam", seed=11, data_seed=4)
m = res.final.metrics
print(f"ARI {m['ari']:.3f}, PAR {m['par']:.3f}, reference acc. {m['reference_accuracy']:.3f}, "
      f"{m['n_concepts']} concepts, words {m['location_words']}")
print("seconds per phase:", {k: round(v, 1) for k, v in res.seconds.items()})

# %% [markdown]
# ## Step (iii): I^R of every list, and the one selected
# One row per iteration. The selected list is the argmax of eq. (16); its words become the
# next LM, so the lexicon of iteration g+1 is recognised with what iteration g selected.

# %%
history = res.iterations
for it in history:
    mi = " ".join(f"{v:5.2f}{'*' if j == it.selected else ' '}" for j, v in enumerate(it.mutual_information))
    print(f"iteration {it.iteration}: I^R {mi}  ARI {it.ari:.3f}  words {it.concept_words}")

fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
mi = np.array([it.mutual_information for it in history])
g = np.arange(1, len(history) + 1)
for j in range(mi.shape[1]):
    axes[0].plot(g, mi[:, j], marker=".", alpha=0.6, label=f"list {j}")
axes[0].plot(g, mi[np.arange(len(g)), [it.selected for it in history]], "k*", ms=10, label="selected")
axes[0].set_xlabel("iteration")
axes[0].set_ylabel("I^R (eq. 16) [nats]")
axes[0].legend(fontsize=7)
axes[1].plot(g, [it.ari for it in history], marker="o")
axes[1].axhline(m["ari"], color="k", ls="--", label="final (Fig. 4C)")
axes[1].set_xlabel("iteration")
axes[1].set_ylabel("ARI of the selected list")
axes[1].legend()
fig.tight_layout()
fig.savefig(Path(tempfile.gettempdir()) / "rescam_algorithm1_iterations.png")

# %% [markdown]
# ## How each true word was segmented, iteration by iteration
# The selected list's location word of every scene (the posterior mode of w_{n z_n}), counted over
# the scenes that say each true word. A word the recognizer garbles often ('hidari' has six
# phonemes) may be learned as a fragment that its noisy variants share
# (docs/algorithm1.md, "Which list eq. (16) selects").

# %%
for word in sorted(set(true_words)):
    scenes_of_word = [n for n, w in enumerate(true_words) if w == word]
    rows = [Counter(it.location_words[n] for n in scenes_of_word).most_common(2) for it in history]
    print(f"{word:>7}: " + " | ".join(", ".join(f"{w} {c}" for w, c in row) for row in rows))

# %% [markdown]
# ## The final step (Fig. 4C) and the lexicon
# After the last iteration the utterances are recognised once more with the last LM (1-best,
# no segmentation) and concepts are learned on those words. Each iteration's lexicon is the
# word types of the list it selected, so it is rebuilt, not only grown, every iteration.

# %%
final_words = res.final_words
print("final recognition of the first three scenes:", final_words[:3])
print("lexicon size per iteration:", [len(it.lexicon) for it in history])
assert len(final_words) == len(scenes.scenes)
