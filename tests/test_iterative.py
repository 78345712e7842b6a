"""Algorithm 1 (rescam.inference.iterative) on a small problem: the loop's bookkeeping, the methods
of Table 9 as switches, selection by eq. (16), the LM update, determinism and the CLI."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from rescam.cli import app
from rescam.config import load_config
from rescam.inference.fit import draws
from rescam.inference.iterative import (LOCATION_CLASS, METHODS, OBJECT_CLASS, get_method, list_scores,
                                        padded_arrays, run_algorithm1, update_lm)
from rescam.inference.mutual_information import plugin_mutual_information
from rescam.lexicon.ngram import ClassNGramLM, KneserNeyLM
from rescam.scenes import save_scenes
from rescam.scenes.simulate import TABLE11_OBJECT_WORDS, simulate_experiment1, simulate_experiment2

# small enough to run in seconds once compiled; not a test of learning quality
SMALL = {"iterative": {"iterations": 2, "final_chains": 2},
         "segmentation": {"lists": 3, "sweeps": 8, "warm_sweeps": 2},
         "inference": {"num_warmup": 10, "num_samples": 20}}


def tiny_experiment2_config(tmp_path):
    """configs/experiment2.toml cut to one ReSCAM+O cell (J = 3, one trial, 4 scenes per concept) with
    the SMALL settings, written to ``tmp_path``: for the scripts that rerun a grid cell.  Returns
    (its path, the experiment as a dict)."""
    from pathlib import Path

    from rescam.grid import experiment_from_dict, experiment_to_toml, load_experiment

    base = Path(__file__).resolve().parents[1] / "configs" / "experiment2.toml"
    data = load_experiment(base).model_dump(mode="json")
    data["experiment"].update(methods=["rescam+o"], candidates=[3], trials=1, per_concept=4)
    for section, values in SMALL.items():
        data["rescam"][section].update(values)
    config = tmp_path / "tiny.toml"
    config.write_text(experiment_to_toml(experiment_from_dict(data)))
    return config, data


@pytest.fixture(scope="module")
def scenes():
    return simulate_experiment1(2, seed=5, per_concept=4)


@pytest.fixture(scope="module")
def cfg():
    return load_config(overrides=SMALL)


@pytest.fixture(scope="module")
def rescam_run(scenes, cfg):
    return run_algorithm1(scenes, cfg, "rescam", seed=3)


def test_methods_are_the_switches_of_table9():
    rows = {name: (m.mutual_information, m.class_lm, m.given_words, m.objects) for name, m in METHODS.items()}
    assert rows == {"baseline": (False, False, False, False), "mi": (True, False, False, False),
                    "clm": (False, True, False, False), "rescam": (True, True, False, False),
                    "truewords": (False, False, True, False), "rescam+o": (True, True, False, True)}
    with pytest.raises(ValueError, match="method: unknown method 'nope'"):
        get_method("nope")


def test_padded_arrays_keep_one_dictionary_per_list():
    cfg = load_config(overrides={"iterative": {"vocab_bucket": 4, "words_bucket": 4}})
    lists = [[["a", "b"], ["c"]], [["x", "y", "z", "w", "v"], ["x"]]]
    ids, mask, vocabs = padded_arrays(lists, cfg)
    assert ids.shape == (2, 2, 8) and len(vocabs[0]) == len(vocabs[1]) == 8   # 5 types -> bucket 8
    assert vocabs[0][:3] == ("a", "b", "c") and vocabs[0][3].startswith("<pad:")
    for k, lst in enumerate(lists):
        for n, utt in enumerate(lst):
            assert [vocabs[k][i] for i in ids[k, n][mask[k, n]]] == utt


def test_update_lm_puts_location_words_in_one_class():
    cfg = load_config()
    sentences = [["kokowa", "migi", "dane"], ["hidari", "desu"], ["kokowa", "mae"]]
    lm, words = update_lm(sentences, ["migi", "hidari", "mae"], cfg, METHODS["rescam"])
    assert isinstance(lm, ClassNGramLM) and words == sorted({w for s in sentences for w in s})
    assert {lm.word_to_class[w] for w in ("migi", "hidari", "mae")} == {LOCATION_CLASS}
    assert lm.word_to_class["kokowa"] == "kokowa"
    # the class history makes "hidari" as likely after "kokowa" as its share of the class allows,
    # although "kokowa hidari" never occurred
    assert lm.logprob("hidari", ("kokowa",)) > lm.logprob("dane", ("kokowa",))
    word_lm, _ = update_lm(sentences, ["migi"], cfg, METHODS["mi"])
    assert isinstance(word_lm, KneserNeyLM)
    assert np.isfinite(word_lm.logprob("ka", ()))          # every syllable stays recognisable


def test_loop_records_every_iteration(rescam_run, scenes, cfg):
    its = rescam_run.iterations
    assert [it.iteration for it in its] == [1, 2]
    for it in its:
        assert len(it.mutual_information) == cfg.segmentation.lists
        assert it.selected == int(np.argmax(it.mutual_information))            # step (iii)
        assert len(it.sentences) == len(scenes.scenes) == len(it.location_words)
        assert set(it.location_words) <= set(it.lexicon) == {w for u in it.sentences for w in u}
        assert set(it.seconds) == {"recognition", "segmentation", "concept_learning", "mi_lm"}
    m = rescam_run.final.metrics
    assert m["method"] == "rescam" and -1 <= m["ari"] <= 1 and 0 <= m["par"] <= 1
    assert len(rescam_run.final_words) == len(scenes.scenes)
    # the final list is recognition only (Fig. 4C): every word is in the last LM's lexicon
    lexicon = set(its[-1].lexicon)
    from rescam.lexicon.recognition import syllable_lexicon
    assert {w for u in rescam_run.final_words for w in u} <= lexicon | set(syllable_lexicon())


def test_same_seed_same_result(rescam_run, scenes, cfg):
    """Also: the on_lists hook (experiments/list_selection.py) sees every list's fit and scores,
    and watching does not change the result."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "experiments" / "list_selection.py"
    spec = importlib.util.spec_from_file_location("list_selection", path)
    list_selection = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(list_selection)
    seen = []

    def on_lists(g, fit, ids, vocabs, scores, k):
        words = list_selection.list_words(fit, vocabs, cfg.estimate.partition)
        seen.append((g, list(scores), k, len(vocabs), ids.shape[0], words[k]))
        # iterative.selection = "plugin" scores each list by its own draws' (C, w_{n z_n}) counts
        plugin = list_scores(fit, ids, "plugin", vocabs)
        for j in range(ids.shape[0]):
            d = draws(fit, j)[0]
            assert plugin[j] == pytest.approx(plugin_mutual_information(d["C"], d["z"], ids[j], len(vocabs[j])))
        with pytest.raises(ValueError, match="iterative.selection: 'nope' is not one of eq16, types, plugin"):
            list_scores(fit, ids, "nope", vocabs)

    again = run_algorithm1(scenes, cfg, "rescam", seed=3, on_lists=on_lists)
    assert [it.mutual_information for it in again.iterations] == [it.mutual_information
                                                                  for it in rescam_run.iterations]
    assert again.final_words == rescam_run.final_words
    assert again.final.metrics["ari"] == rescam_run.final.metrics["ari"]
    assert [s[0] for s in seen] == [1, 2]
    for (g, scores, k, n_vocabs, n_ids, words), it in zip(seen, rescam_run.iterations):
        assert scores == it.mutual_information and k == it.selected
        assert n_vocabs == n_ids == cfg.segmentation.lists
        assert words == it.concept_words          # the selected list's words, as the loop records them
    assert list_selection.exact_count(["mae", "hida", "migi"], ["mae", "hidari", "migi", "ushiro"]) == 2


def test_one_list_methods_do_not_select(scenes, cfg):
    run = run_algorithm1(scenes, cfg, "baseline", seed=3)
    assert all(len(it.mutual_information) == 1 and it.selected == 0 for it in run.iterations)


def test_truewords_skips_the_loop(scenes, cfg):
    run = run_algorithm1(scenes, cfg, "truewords", seed=3)
    assert run.iterations == [] and run.final_words is None
    assert run.final.metrics["location_words"]


def test_cli_learn_writes_iterations(tmp_path, scenes):
    data = tmp_path / "scenes.json"
    save_scenes(scenes, data)
    config = tmp_path / "small.toml"
    config.write_text("[iterative]\niterations = 1\nfinal_chains = 2\n[segmentation]\nlists = 2\nsweeps = 5\n"
                      "warm_sweeps = 2\n[inference]\nnum_warmup = 10\nnum_samples = 20\n")
    res = CliRunner().invoke(app, ["learn", "--data", str(data), "--method", "mi", "--out", str(tmp_path / "run"),
                                   "--config", str(config)])
    assert res.exit_code == 0, res.output
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["method"] == "mi" and len(metrics["iterations"]) == 1
    assert len(metrics["mutual_information"][0]) == 2
    its = json.loads((tmp_path / "run" / "iterations.json").read_text())
    assert len(its[0]["sentences"]) == len(scenes.scenes)
    assert len((tmp_path / "run" / "final_words.txt").read_text().splitlines()) == len(scenes.scenes)
    bad = CliRunner().invoke(app, ["learn", "--data", str(data), "--method", "xyz", "--out", str(tmp_path / "r2")])
    assert bad.exit_code == 2 and "unknown method 'xyz'" in bad.output


def test_update_lm_gives_object_words_their_own_class():
    cfg = load_config()
    sentences = [["kokowa", "terebi", "no", "migi", "dane"], ["tsukue", "yori", "hidari", "desu"]]
    lm, _ = update_lm(sentences, ["migi", "hidari"], cfg, METHODS["rescam+o"], object_words=["terebi", "tsukue"])
    assert {lm.word_to_class[w] for w in ("terebi", "tsukue")} == {OBJECT_CLASS}
    assert {lm.word_to_class[w] for w in ("migi", "hidari")} == {LOCATION_CLASS}
    assert lm.word_to_class["no"] == "no"


def test_rescam_o_runs_algorithm1_and_scores_object_words(cfg):
    """ReSCAM+O through the whole loop on Experiment II scenes (tiny settings: bookkeeping, not
    quality): I^O + I^R per list, object words per scene per iteration, eq. (25) words and their PAR."""
    scenes = simulate_experiment2(2, seed=5, per_concept=4)
    res = run_algorithm1(scenes, cfg, "rescam+o", seed=3)
    assert len(res.iterations) == 2 and all(len(it.mutual_information) == 3 for it in res.iterations)
    assert all(len(it.object_words) == 16 for it in res.iterations)
    m = res.final.metrics
    assert len(m["learned_object_words"]) == 5 and set(m["object_words"]) <= set(TABLE11_OBJECT_WORDS)
    assert 0.0 <= m["object_par"] <= 1.0 and "C_O" in res.final.fit.samples
    assert res.final.estimate.object_table.shape[0] == 5


def test_selection_setting_changes_the_score_of_step_iii(scenes):
    """iterative.selection = "plugin": step (iii) records and maximises the plug-in MI of each
    list (not eq. 16), read from the config alone."""
    cfg = load_config(overrides={**SMALL, "iterative": {**SMALL["iterative"], "selection": "plugin"}})
    seen = []

    def on_lists(g, fit, ids, vocabs, scores, k):
        seen.append((list(scores), k, list_scores(fit, ids, "plugin", vocabs), list_scores(fit, ids)))

    run = run_algorithm1(scenes, cfg, "rescam", seed=3, on_lists=on_lists)
    for (scores, k, plugin, eq16), it in zip(seen, run.iterations):
        assert scores == plugin == it.mutual_information and k == it.selected == int(np.argmax(plugin))
        assert not np.allclose(plugin, eq16)          # a different score, not eq. (16) renamed


def test_plugin_selection_with_rescam_o_adds_the_object_words(scenes):
    """iterative.selection = "plugin" with ReSCAM+O: each list scores I^R + I^O read the plug-in
    way, the object half over the scenes that have an object word; "types" is refused by key."""
    from rescam.inference.mutual_information import object_plugin_mutual_information

    cfg = load_config(overrides={**SMALL, "iterative": {**SMALL["iterative"], "selection": "plugin"}})
    exp2 = simulate_experiment2(2, seed=5, per_concept=4)
    seen = []

    def on_lists(g, fit, ids, vocabs, scores, k):
        halves = []
        for j in range(ids.shape[0]):
            d, _ = draws(fit, j)
            v = len(vocabs[j])
            halves.append((plugin_mutual_information(d["C"], d["z"], ids[j], v),
                           object_plugin_mutual_information(d["C_O"], d["z_O"], d["z"], ids[j], v)))
        seen.append((list(scores), k, halves))
        with pytest.raises(ValueError, match="iterative.selection: 'types' is implemented for ReSCAM only"):
            list_scores(fit, ids, "types", vocabs)

    run = run_algorithm1(exp2, cfg, "rescam+o", seed=3, on_lists=on_lists)
    assert len(seen) == len(run.iterations) == 2
    for (scores, k, halves), it in zip(seen, run.iterations):
        assert scores == pytest.approx([r + o for r, o in halves], rel=1e-12)
        assert any(o > 0 for _, o in halves)                 # the object half is there, not zero
        assert k == it.selected == int(np.argmax(scores))


@pytest.mark.parametrize("method, weight", [("rescam", 0.0), ("rescam+o", 0.0), ("rescam", 1.0)])
def test_consensus_selection_picks_the_list_closest_to_the_others(scenes, method, weight):
    """iterative.selection = "consensus": the recorded scores stay eq. (16)'s (I^O + I^R), the
    agreement of every list is recorded, and the selected list is the one whose scenes' location
    (with ReSCAM+O also object) words agree most with the lists', weighed equally or by
    exp(consensus_weight x eq. 16), recomputed here by hand."""
    from rescam.inference.iterative import scene_location_words

    cfg = load_config(overrides={**SMALL, "iterative": {**SMALL["iterative"], "selection": "consensus",
                                                       "consensus_weight": weight}})
    data = scenes if method == "rescam" else simulate_experiment2(2, seed=5, per_concept=4)
    seen = []

    def on_lists(g, fit, ids, vocabs, scores, k):
        K = ids.shape[0]
        sites = ["z"] + (["z_O"] if method == "rescam+o" else [])
        words = {site: [scene_location_words(fit, j, ids, vocabs[j], site) for j in range(K)] for site in sites}
        p = np.exp(weight * (np.asarray(scores) - max(scores)))
        p /= p.sum()
        agree = np.zeros(K)
        for j in range(K):
            for site in sites:
                agree[j] += sum(p[i] * np.mean([a == b for a, b in zip(words[site][j], words[site][i])])
                                for i in range(K)) / len(sites)
        best = np.flatnonzero(np.isclose(agree, agree.max()))
        seen.append((list(scores), list_scores(fit, ids, "eq16", vocabs), k, agree,
                     int(best[np.argmax(np.asarray(scores)[best])])))

    run = run_algorithm1(data, cfg, method, seed=3, on_lists=on_lists)
    assert len(seen) == len(run.iterations) == 2
    for (scores, eq16, k, agree, expected), it in zip(seen, run.iterations):
        assert scores == eq16 == it.mutual_information
        assert k == it.selected == expected
        # the same sums of at most K = 3 shares in another order: only float rounding (~1e-16) differs
        assert it.consensus == pytest.approx(agree.tolist(), abs=1e-12)
        assert it.summary()["consensus"] == it.consensus


def test_on_segmented_sees_the_state_of_each_iterations_lists_and_changes_nothing(scenes, cfg, rescam_run):
    """The hook is called once per iteration, after the sweeps, with the segmenter whose chain k
    holds list k of that iteration (the selected one is the LM's corpus); the run with the hook
    gives the same lists and final words as the one without (same seed)."""
    seen = []

    def on_segmented(g, seg):
        seen.append((g, seg.lists().words))

    run = run_algorithm1(scenes, cfg, "rescam", seed=3, on_segmented=on_segmented)
    assert [g for g, _ in seen] == [1, 2]
    for (g, lists), it in zip(seen, run.iterations):
        assert lists[it.selected] == it.sentences
    assert [it.sentences for it in run.iterations] == [it.sentences for it in rescam_run.iterations]
    assert run.final_words == rescam_run.final_words


def _run_keeping_the_last_lists(data, cfg, method):
    """Algorithm 1 (seed 3) and what the hooks saw at iteration G: the K lists, their fit, padded ids,
    vocabularies and the selected index."""
    last = {}

    def on_segmented(g, seg):
        last["lists"] = seg.lists().words

    def on_lists(g, fit, ids, vocabs, scores, k):
        last.update(fit=fit, ids=ids, vocabs=vocabs, k=k)

    return run_algorithm1(data, cfg, method, seed=3, on_segmented=on_segmented, on_lists=on_lists), last


def test_final_lm_lists_pools_every_list_of_the_last_iteration(cfg):
    """iterative.final_lm = "lists": the final recognition's LM is built from all K lists of
    iteration G, each with its own location and object words (pooled_corpus), and the final
    iteration recomputed from the hooks with final_iteration gives the same words and estimate; the
    default ("selected") is the selected list's corpus, as final_iteration of that corpus gives."""
    from rescam.inference.iterative import final_iteration, pooled_corpus, scene_location_words
    from rescam.lexicon.pipeline import phoneme_lattices

    data = simulate_experiment2(2, seed=5, per_concept=4)
    method = get_method("rescam+o")
    pooled_cfg = cfg.model_copy(update={"iterative": cfg.iterative.model_copy(update={"final_lm": "lists"})})
    run, last = _run_keeping_the_last_lists(data, pooled_cfg, method)
    corpus = pooled_corpus(last["fit"], last["ids"], last["vocabs"], last["lists"], method)
    sentences, loc, obj, n = corpus
    K, N = len(last["lists"]), len(data.scenes)
    assert n == K == 3 and len(sentences) == len(loc) == len(obj) == K * N
    assert sentences[N:2 * N] == last["lists"][1]
    assert loc[2 * N:] == scene_location_words(last["fit"], 2, last["ids"], last["vocabs"][2])
    phon = phoneme_lattices(data, pooled_cfg, seed=3)
    lm, lexicon = update_lm(sentences, loc, pooled_cfg, method, obj)
    assert set(lexicon) == {w for lst in last["lists"] for u in lst for w in u}
    final, words = final_iteration(phon, data.to_arrays(), data, pooled_cfg, method, lm, lexicon, sentences, n, 3)
    assert words == run.final_words
    assert final.metrics["object_words"] == run.final.metrics["object_words"]
    # the selected list's corpus reproduces the default run (same seeds, only the final LM differs)
    default = run_algorithm1(data, cfg, method, seed=3)
    assert [it.sentences for it in default.iterations] == [it.sentences for it in run.iterations]
    it = run.iterations[-1]
    lm, lexicon = update_lm(it.sentences, it.location_words, cfg, method, it.object_words)
    _, selected_words = final_iteration(phon, data.to_arrays(), data, cfg, method, lm, lexicon, it.sentences, 1, 3)
    assert selected_words == default.final_words


def test_final_unglue_with_the_selected_list_splits_that_lists_corpus(cfg):
    """iterative.final_unglue with final_lm = "selected": the final LM's corpus is the selected
    list's with its glued location words split (pooled_corpus of [k], concepts from the partition
    estimate of its draws), and the run's final is final_iteration of that corpus."""
    from rescam.inference.estimate import PARTITION_ESTIMATORS
    from rescam.inference.fit import draws
    from rescam.inference.glue import split_glued
    from rescam.inference.iterative import final_iteration, pooled_corpus, scene_location_words
    from rescam.lexicon.pipeline import phoneme_lattices

    data = simulate_experiment2(2, seed=5, per_concept=4)
    method = get_method("rescam+o")
    unglue_cfg = cfg.model_copy(update={"iterative": cfg.iterative.model_copy(update={"final_unglue": 1})})
    run, last = _run_keeping_the_last_lists(data, unglue_cfg, method)
    fit, ids, vocabs, k = last["fit"], last["ids"], last["vocabs"], last["k"]
    sentences, loc, obj, n = pooled_corpus(fit, ids, vocabs, last["lists"], method, [k], 1)
    partition = PARTITION_ESTIMATORS["vi"](draws(fit, k)[0]["C"].astype(np.int64))[1]
    expected = split_glued(last["lists"][k], scene_location_words(fit, k, ids, vocabs[k]), partition, 1)
    assert n == 1 and (sentences, loc) == expected[:2]
    lm, lexicon = update_lm(sentences, loc, unglue_cfg, method, obj)
    phon = phoneme_lattices(data, unglue_cfg, seed=3)
    _, words = final_iteration(phon, data.to_arrays(), data, unglue_cfg, method, lm, lexicon, sentences, n, 3)
    assert words == run.final_words


def test_final_variants_of_k_copies_of_a_list_are_that_lists():
    """The channel's thresholds scale with the lists pooled, so pooling changes which words get
    variants only through what the lists say, not through how many lists there are."""
    from rescam.inference.iterative import final_variants

    channel = load_config(overrides={"segmentation": {"channel_eps": 0.02, "channel_deletion_share": 0.5,
                                                      "channel_two_edit_units": 4}})
    sentences = ([["terebi", "no", "hidari"]] * 4 + [["tereba", "no", "hidari"]] + [["pasokoN", "yori", "mae"]] * 3
                 + [["pasogoN", "yori", "mae"]])
    one = final_variants(sentences, channel)
    # said in >= 3 sentences with >= 2 units; 'tereba' (1 sentence) is read as 'terebi', not a word
    assert set(one) == {"terebi", "hidari", "pasokoN", "yori", "mae"}
    assert ("t", "e", "r", "e", "b", "a") in one["terebi"]
    assert final_variants(sentences * 3, channel, lists=3) == one
    unscaled = final_variants(sentences * 3, channel, lists=1)      # 3 sentences now: 'tereba' is a word
    assert "tereba" in unscaled and "pasogoN" in unscaled
