# %% [markdown]
# # From utterances to candidate word-sequence lists (Sec. 3.3.1)
#
# A jupytext "percent" notebook (open it in Jupyter with jupytext, or run it as a script;
# `tests/test_notebooks.py` executes it top to bottom). It follows one Experiment I corpus
# through the lexicon:
#
# 1. simulated phoneme lattices;
# 2. recognition with the initial, syllable-only LM;
# 3. syllable lattices;
# 4. unsupervised word segmentation (K lists);
# 5. the arrays that the models take.
#
# The sweeps are kept short so that it runs in about a minute. The defaults
# (`configs/default.toml`) use 100.

# %%
import numpy as np

from rescam.config import load_config
from rescam.evaluation.segmentation import par_coverage, segmentation_scores
from rescam.lexicon.pipeline import make_segmenter, phoneme_lattices, syllable_lattices, text_units
from rescam.lexicon.recognizer import one_best
from rescam.scenes import simulate_experiment1

cfg = load_config(None, {"segmentation.sweeps": 30, "segmentation.lists": 4})
scenes = simulate_experiment1(3, seed=0)
truth = [sc.utterance.transcript for sc in scenes.scenes]
print(truth[:3])

# %% [markdown]
# ## 1. A simulated phoneme lattice
# At the default phoneme error rate (20%) the best path has substitutions, insertions and
# deletions. Competing arcs often hold the correct phoneme, which the segmenter's language model
# can pick later.

# %%
phon = phoneme_lattices(scenes, cfg, seed=0)
lat = phon[0]
print(f"{lat.n_nodes} nodes, {lat.n_arcs} arcs; truth {truth[0]!r}")
for labels, score in lat.nbest(3):
    print(f"{score:8.2f}  {''.join(labels)}")
post = lat.arc_posteriors()
print("arcs with posterior > 0.9:", int(np.sum(post > 0.9)), "of", lat.n_arcs)

# %% [markdown]
# ## 2-3. Recognition with the uniform syllable LM, then syllable lattices

# %%
syl = syllable_lattices(phon, cfg)
print(syl[0].nbest(2))
print("1-best phonemes:", "".join(one_best(phon[0])))

# %% [markdown]
# ## 4. Segmentation: K independent chains give K lists
# The sampler keeps its state, so calling `set_corpus` again with new lattices (the next
# iteration of Algorithm 1) continues from there: a warm start.

# %%
seg = make_segmenter(cfg, units="syllable", lists=cfg.segmentation.lists, seed=0)
seg.set_corpus(syl)
log_z = seg.run()
print("log Z, first and last sweep of each chain:", np.round(log_z[:, [0, -1]], 1).tolist())
lists = seg.lists()
for k in range(len(lists.words)):
    print(k, " | ".join(" ".join(u) for u in lists.words[k][:3]))

# %%
cov = par_coverage(("mae", "ushiro", "migi", "hidari"), [lists.lexicon(k) for k in range(len(lists.words))])
{w: (c["n_lists"], c["best_entry"]) for w, c in cov.items()}

# %% [markdown]
# ## The same from clean text (spaces removed)
# Boundary F against the true segmentation, one value per list.

# %%
text_seg = make_segmenter(cfg, units="syllable", lists=4, seed=1)
text_seg.set_text(text_units(truth, "syllable"))
text_seg.run()
tl = text_seg.lists()
print([round(segmentation_scores(lst, [t.split() for t in truth]).boundary_f, 3) for lst in tl.words])

# %% [markdown]
# ## 5. What leaves `lexicon/`: arrays
# Padded word ids `[K, N, T]`, a mask and the shared vocabulary: the `words` input of
# `rescam.inference.fit`.

# %%
ids, mask, vocab = lists.arrays()
print(ids.shape, mask.sum(axis=-1)[0, :5], len(vocab))
