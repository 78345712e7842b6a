"""The experiment grid (rescam.grid, `rescam experiment`): config errors naming the key, cell order,
seeds, resume (finished rows kept, a cut last line dropped, failures retried), the stored-experiment
check, Dask, SIGKILL of the runner, and one real smoke grid end to end.

Most tests inject the cheap trial functions of tests/_grid_trials.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from _grid_trials import fake_trial
from rescam.cli import app
from rescam.config import ConfigError, RescamConfig
from rescam.grid import (TRIAL_FN_ENV, Cell, cell_inputs, cells, experiment_from_dict, experiment_to_toml,
                         load_experiment, read_rows, run_grid)
from rescam.scenes.simulate import six_concepts_spec
from rescam.trial import data_seed, trial_seed

REPO = Path(__file__).resolve().parents[1]
TESTS = REPO / "tests"
runner = CliRunner()


def _table(**over) -> dict:
    return {"name": "test", "methods": ["baseline", "mi", "truewords"], "candidates": [3, 5], "trials": 3,
            "base_seed": 0, **over}


def _exp(**over):
    return experiment_from_dict({"experiment": _table(**over), "rescam": {"iterative": {"iterations": 2}}})


def _write(path: Path, extra: str = "", **over) -> Path:
    lines = ["[experiment]", *(f"{k} = {json.dumps(v)}" for k, v in _table(**over).items()), extra]
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(exp, out, **kw):
    return run_grid(exp, out, workers=1, progress=False, trial_fn=kw.pop("trial_fn", fake_trial), **kw)


def _csv(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "table.csv").drop(columns=["seconds", "phase_seconds"])


def _same_tables(a: Path, b: Path) -> None:
    pd.testing.assert_frame_equal(_csv(a), _csv(b))


# --- config -------------------------------------------------------------------------------------

@pytest.mark.parametrize("over, extra, expected", [
    ({"methods": ["baseline", "nope"]}, "", "experiment.methods.1: Input should be 'baseline'"),
    ({"candidates": [3, 0]}, "", "experiment.candidates.1: Input should be greater than or equal to 1"),
    ({"candidates": [3, 3]}, "", "experiment.candidates: duplicate values [3]"),
    ({"trials": 0}, "", "experiment.trials: Input should be greater than or equal to 1"),
    ({}, "[rescam.iterative]\nfoo = 1", "rescam.iterative.foo: unknown key"),
    ({}, "[rescam.priors.kappa]\nfamily = 'weibull'", "rescam.priors.kappa.family: unknown prior family"),
    ({}, "[lang]\nname = 'x'", "lang: unknown key"),
    ({"config": "missing.toml"}, "", "experiment.config: file not found"),
])
def test_config_errors_name_the_key(tmp_path, over, extra, expected):
    with pytest.raises(ConfigError) as err:
        load_experiment(_write(tmp_path / "e.toml", extra, **over))
    assert expected in str(err.value) and str(err.value).startswith(str(tmp_path / "e.toml"))


def test_config_file_is_the_base_of_the_overrides(tmp_path):
    (tmp_path / "base.toml").write_text("[iterative]\niterations = 3\nchains = 2\n")
    exp = load_experiment(_write(tmp_path / "e.toml", "[rescam.iterative]\niterations = 7", config="base.toml"))
    assert (exp.rescam.iterative.iterations, exp.rescam.iterative.chains) == (7, 2)


def _language_file(path: Path) -> Path:
    exp = experiment_from_dict({"experiment": _table(), "language": six_concepts_spec().model_dump(mode="json")})
    path.write_text(experiment_to_toml(exp))
    return path


def test_language_key_takes_another_files_language_and_local_keys_go_on_top(tmp_path):
    base = load_experiment(_language_file(tmp_path / "grid.toml"))
    exp = load_experiment(_write(tmp_path / "e.toml", language="grid.toml"))
    assert exp.language == base.language and exp.language.name == "six_concepts"
    changed = load_experiment(_write(tmp_path / "f.toml", "[language]\ndistance_mean = 2.5", language="grid.toml"))
    assert changed.language == base.language.model_copy(update={"distance_mean": 2.5})
    # what the runner writes back is self-contained: it loads to the same experiment without grid.toml
    (tmp_path / "run.toml").write_text(experiment_to_toml(changed))
    (tmp_path / "grid.toml").unlink()
    assert load_experiment(tmp_path / "run.toml") == changed


def test_cell_inputs_are_the_condition_settings_scenes_and_seeds_of_the_grid_row():
    """A comparison config's cell: its condition's settings over the base, its language's scenes
    (Experiment II's object words, 19 per concept), and the seeds the grid gives that row."""
    path = REPO / "configs/experiment2_block_beam_length375.toml"
    exp = load_experiment(path)
    name = exp.conditions[0].name
    cfg, spec, scenes, dseed, seed = cell_inputs(path, name, "rescam+o", 3, 7)
    assert cfg == exp.settings(name)[0] and cfg.segmentation.length_mean == 3.75
    assert spec.object_words == exp.language.object_words and len(scenes.scenes) == 4 * 19
    assert (dseed, seed) == (data_seed(0, 3, 7), trial_seed(0, "rescam+o", 3, 7))


@pytest.mark.parametrize("setup, ref, expected", [
    (None, "missing.toml", "experiment.language: file not found"),
    ("plain", "plain.toml", "experiment.language: {d}/plain.toml has no [language] table"),
    ("chained", "chained.toml", "takes its language from another file; name that file instead"),
    (None, "e.toml", "experiment.language: names this file itself"),
    (None, 3, "experiment.language: must be the path of an experiment TOML, got 3"),
])
def test_language_key_errors_name_the_key(tmp_path, setup, ref, expected):
    if setup == "plain":
        _write(tmp_path / "plain.toml")
    elif setup == "chained":
        _language_file(tmp_path / "grid.toml")
        _write(tmp_path / "chained.toml", language="grid.toml")
    with pytest.raises(ConfigError) as err:
        load_experiment(_write(tmp_path / "e.toml", language=ref))
    assert expected.format(d=tmp_path) in str(err.value), str(err.value)


def test_shipped_configs():
    paper = load_experiment(REPO / "configs/experiment1.toml")
    assert paper.experiment.methods == ["baseline", "mi", "clm", "rescam", "truewords"]
    assert (paper.experiment.candidates, paper.experiment.trials) == ([3, 5, 10, 15, 20], 50)
    assert paper.rescam == RescamConfig() and paper.language is None and len(cells(paper)) == 1250
    smoke = load_experiment(REPO / "configs/experiment1_smoke.toml")
    assert len(cells(smoke)) == 4 and smoke.rescam.iterative.iterations == 1
    exp2 = load_experiment(REPO / "configs/experiment2.toml")
    assert exp2.experiment.methods == ["rescam", "rescam+o"] and len(cells(exp2)) == 500
    assert exp2.language.object_words == ("terebi", "seNpuuki", "sukuriiN", "tsukue", "pasokoN")
    assert exp2.language.function_words == ("no", "yori")
    # the paper's settings, but without the role-exchange moves, which the stored grid predates
    assert not exp2.rescam.inference.role_moves
    with_moves = exp2.rescam.inference.model_copy(update={"role_moves": True})
    assert exp2.rescam.model_copy(update={"inference": with_moves}) == RescamConfig()
    madeup = load_experiment(REPO / "configs/experiment2_madeup.toml")
    assert not set(madeup.language.object_words) & set(exp2.language.object_words)


_LONG = {"inference": {"num_warmup": 500, "num_samples": 1000}}
_CRP01 = {"partition": {"family": "crp", "alpha": 0.1}}


def _with(setting: dict, section: str, **values) -> dict:
    """``setting`` with ``values`` added to (or replacing keys of) one of its sections."""
    return {**setting, section: {**setting.get(section, {}), **values}}


def _beam96(setting: dict) -> dict:
    return _with(setting, "segmentation", max_paths=96)


# The settings the comparison configs build on, from experiment1_consensus's condition by adding
# keys: experiment1_block's consensus condition (block moves), experiment2_consensus's (two-unit
# substitutions), experiment2_block's (both) and experiment2_block_beam's (and max_paths 96).
_E1_CONSENSUS = {
    "segmentation": {"channel_eps": 0.02, "channel_deletion_share": 0.5}, "recognition": {"lm_scale": 2.0},
    "priors": _CRP01, "iterative": {"final_channel": True, "selection": "consensus"},
    "inference": {"init_partition": "spread"}}
_E1_BLOCK_CONSENSUS = _with(_E1_CONSENSUS, "segmentation", block_moves=20)
_E2_CONSENSUS = _with(_E1_CONSENSUS, "segmentation", channel_two_edit_units=4)
_E2_BLOCK = _with(_E2_CONSENSUS, "segmentation", block_moves=20)
_E2_BLOCK_BEAM_NAME = "ch002_del05_two4_lm2_crp01_final_spread_consensus_block20_beam96"
_E2_BLOCK_BEAM = _beam96(_E2_BLOCK)
_E2_LEN375 = _with(_E2_BLOCK_BEAM, "segmentation", length_mean=3.75)   # experiment2_block_beam_length375's
_EQ16 = {"final_channel": True}     # the same 'iterative' section without the consensus
_E1_BEST = _beam96(_E1_BLOCK_CONSENSUS)   # experiment1_block_beam's condition, issue 4's best setting
_E1_BEST_HALF = _with(_E1_BEST, "segmentation", sweeps=50, warm_sweeps=5)
_E1_BEST_EQ16 = {**_E1_BEST, "iterative": _EQ16}
# the same with the paper's alpha^R (no 'priors'): only settings the paper does not state differ
_E1_PAPER_EQ16 = {k: v for k, v in _E1_BEST_EQ16.items() if k != "priors"}
_E1_TWO3 = _with(_E1_PAPER_EQ16, "segmentation", channel_two_edit_units=3)   # + two-unit substitutions from 3 units


@pytest.mark.parametrize("grid_name, name, changed", [
    ("experiment2", "experiment2_selection", {"plugin": {"iterative": {"selection": "plugin"}}}),
    ("experiment2", "experiment2_beam", {"beam96_eq16": {"segmentation": {"max_paths": 96}},
                                         "beam96_plugin": {"segmentation": {"max_paths": 96},
                                                           "iterative": {"selection": "plugin"}}}),
    ("experiment1", "experiment1_heldout", {"paper": {}, "plugin": {"iterative": {"selection": "plugin"}},
                                            "long": _LONG, "plugin_long": {"iterative": {"selection": "plugin"}, **_LONG},
                                            "crp01_eq16": {"priors": _CRP01},
                                            "crp01_plugin": {"priors": _CRP01, "iterative": {"selection": "plugin"}}}),
    ("experiment1", "experiment1_consensus", {"ch002_del05_lm2_crp01_final_spread_consensus": _E1_CONSENSUS}),
    ("experiment1", "experiment1_sweeps", {"paper": {},
                                           "sweeps50_warm5": {"segmentation": {"sweeps": 50, "warm_sweeps": 5}}}),
    ("experiment1", "experiment1_consensus_weighted", {
        "ch002_del05_lm2_crp01_final_spread_consensus_w1": _with(_E1_CONSENSUS, "iterative", consensus_weight=1.0)}),
    ("experiment1", "experiment1_block", {
        "ch002_del05_lm2_crp01_final_spread_block20": {**_E1_BLOCK_CONSENSUS, "iterative": _EQ16},
        "ch002_del05_lm2_crp01_final_spread_consensus_block20": _E1_BLOCK_CONSENSUS}),
    ("experiment1", "experiment1_block_beam", {
        "ch002_del05_lm2_crp01_final_spread_consensus_block20_beam96": _E1_BEST}),
    ("experiment1", "experiment1_block_beam_sweeps", {
        "ch002_del05_lm2_crp01_final_spread_consensus_block20_beam96": _E1_BEST,
        "ch002_del05_lm2_crp01_final_spread_consensus_block20_beam96_sweeps50_warm5": _E1_BEST_HALF}),
    ("experiment1", "experiment1_block_beam_fast", {
        "ch002_del05_lm2_crp01_final_spread_consensus_block20_beam96_sweeps50_warm5": _E1_BEST_HALF}),
    ("experiment1", "experiment1_block_beam_eq16", {
        "ch002_del05_lm2_crp01_final_spread_eq16_block20_beam96": _E1_BEST_EQ16,
        # the paper's alpha^R as well: only settings the paper does not state differ
        "ch002_del05_lm2_final_spread_eq16_block20_beam96": _E1_PAPER_EQ16}),
    ("experiment1", "experiment1_block_beam_eq16_two3", {"ch002_del05_two3_lm2_final_spread_eq16_block20_beam96": _E1_TWO3}),
    ("experiment1", "experiment1_block_beam_eq16_two3_heldout", {
        "ch002_del05_two3_lm2_final_spread_eq16_block20_beam96": _E1_TWO3}),
    ("experiment1_madeup", "experiment1_madeup_two3", {"ch002_del05_two3_lm2_final_spread_eq16_block20_beam96": _E1_TWO3}),
    ("experiment2", "experiment2_block", {"ch002_del05_two4_lm2_crp01_final_spread_consensus_block20": _E2_BLOCK}),
    ("experiment2", "experiment2_block_beam", {_E2_BLOCK_BEAM_NAME: _E2_BLOCK_BEAM}),
    ("experiment2", "experiment2_block_beam_j20", {_E2_BLOCK_BEAM_NAME: _E2_BLOCK_BEAM}),
    ("experiment2", "experiment2_block_beam_heldout", {_E2_BLOCK_BEAM_NAME: _E2_BLOCK_BEAM}),
    ("experiment2_madeup", "experiment2_madeup_block_beam", {_E2_BLOCK_BEAM_NAME: _E2_BLOCK_BEAM}),
    ("experiment2", "experiment2_per", {"per000": {"recognizer": {"per": 0.0}}, "per010": {"recognizer": {"per": 0.1}},
                                        "per005": {"recognizer": {"per": 0.05}},
                                        "block_beam_per010": _with(_E2_BLOCK_BEAM, "recognizer", per=0.1),
                                        "block_beam_per005": _with(_E2_BLOCK_BEAM, "recognizer", per=0.05)}),
    ("experiment2", "experiment2_block_beam_eq16", {
        "ch002_del05_two4_lm2_crp01_final_spread_eq16_block20_beam96": {**_E2_BLOCK_BEAM, "iterative": _EQ16}}),
    ("experiment2", "experiment2_block_beam_sweeps", {
        _E2_BLOCK_BEAM_NAME + "_sweeps50_warm5": _with(_E2_BLOCK_BEAM, "segmentation", sweeps=50, warm_sweeps=5)}),
    ("experiment2", "experiment2_block_beam_two3", {
        "ch002_del05_two3_lm2_crp01_final_spread_consensus_block20_beam96":
            _with(_E2_BLOCK_BEAM, "segmentation", channel_two_edit_units=3)}),
    ("experiment2", "experiment2_block_beam_insertions", {
        "ch002_del05_two4_ins_lm2_crp01_final_spread_consensus_block20_beam96":
            _with(_E2_BLOCK_BEAM, "segmentation", channel_insertions=True)}),
    ("experiment2", "experiment2_block_beam_eps01", {
        "ch010_del05_two4_lm2_crp01_final_spread_consensus_block20_beam96":
            _with(_E2_BLOCK_BEAM, "segmentation", channel_eps=0.1)}),
    ("experiment2", "experiment2_block_beam_length", {
        _E2_BLOCK_BEAM_NAME + "_len45": _with(_E2_BLOCK_BEAM, "segmentation", length_mean=4.5)}),
    ("experiment2", "experiment2_block_beam_final_lists", {
        _E2_BLOCK_BEAM_NAME + "_finallists": _with(_E2_BLOCK_BEAM, "iterative", final_lm="lists")}),
    ("experiment2", "experiment2_block_beam_unglue", {
        _E2_BLOCK_BEAM_NAME + "_finallists_unglue3": _with(_E2_BLOCK_BEAM, "iterative", final_lm="lists",
                                                           final_unglue=3)}),
    ("experiment2", "experiment2_block_beam_objects", {
        _E2_BLOCK_BEAM_NAME + "_finallists_unglue3_lists_objects3": _with(
            _E2_BLOCK_BEAM, "iterative", final_lm="lists", final_unglue=3, final_unglue_scope="lists",
            final_object_words=3)}),
    ("experiment2_madeup", "experiment2_madeup_block_beam_unglue", {
        _E2_BLOCK_BEAM_NAME + "_finallists_unglue3": _with(_E2_BLOCK_BEAM, "iterative", final_lm="lists",
                                                           final_unglue=3)}),
    ("experiment2", "experiment2_block_beam_objects_heldout", {
        _E2_BLOCK_BEAM_NAME + "_finallists_unglue3_lists_objects3": _with(
            _E2_BLOCK_BEAM, "iterative", final_lm="lists", final_unglue=3, final_unglue_scope="lists",
            final_object_words=3)}),
    ("experiment2_madeup", "experiment2_madeup_block_beam_objects", {
        _E2_BLOCK_BEAM_NAME + "_finallists_unglue3_lists_objects3": _with(
            _E2_BLOCK_BEAM, "iterative", final_lm="lists", final_unglue=3, final_unglue_scope="lists",
            final_object_words=3)}),
    ("experiment2_madeup", "experiment2_madeup_block_beam_final_lists", {
        _E2_BLOCK_BEAM_NAME + "_finallists": _with(_E2_BLOCK_BEAM, "iterative", final_lm="lists")}),
    ("experiment2", "experiment2_block_beam_length375", {
        _E2_BLOCK_BEAM_NAME + "_len375": _E2_LEN375}),
    ("experiment2", "experiment2_block_beam_length375_heldout", {
        _E2_BLOCK_BEAM_NAME + "_len375": _E2_LEN375}),
    ("experiment2", "experiment2_block_beam_weighted", {
        "ch002_del05_two4_lm2_crp01_final_spread_consensus_w1_block20_beam96":
            _with(_E2_BLOCK_BEAM, "iterative", consensus_weight=1.0)}),
    ("experiment2", "experiment2_consensus", {"ch002_del05_two4_lm2_crp01_final_spread_consensus": _E2_CONSENSUS}),
])
def test_comparisons_are_paired_with_the_grid(grid_name, name, changed):
    """The comparison configs' rows are read against their grid's own rows (docs/rescam_o.md,
    docs/algorithm1.md): same base seed, language and per-concept count, trials inside the grid's,
    so the same scenes and random streams, and each condition differs from the paper's settings
    only in the keys it names."""
    grid = load_experiment(REPO / f"configs/{grid_name}.toml")
    exp = load_experiment(REPO / f"configs/{name}.toml")
    assert {c.trial for c in cells(exp)} <= {c.trial for c in cells(grid)}
    assert exp.language == grid.language and exp.experiment.base_seed == grid.experiment.base_seed
    assert exp.experiment.per_concept == grid.experiment.per_concept and exp.rescam == grid.rescam
    assert set(exp.experiment.methods) <= set(grid.experiment.methods)
    assert {c.name for c in exp.conditions} == set(changed)
    for cond, keys in changed.items():
        cfg, lang = exp.settings(cond)
        expected = grid.rescam.model_dump()          # the paper's settings with the named keys replaced
        for section, values in keys.items():
            expected[section].update(values)
        assert lang == grid.language and cfg.model_dump() == expected


def test_experiment_toml_round_trip(tmp_path):
    exp = experiment_from_dict({"experiment": _table(per_concept=4),
                                "language": six_concepts_spec().model_dump(mode="json")})
    (tmp_path / "x.toml").write_text(experiment_to_toml(exp))
    assert load_experiment(tmp_path / "x.toml") == exp


# --- conditions (Appendix B) -------------------------------------------------------------------

def _conditions_exp(**over):
    return experiment_from_dict({
        "experiment": _table(**over), "rescam": {"iterative": {"iterations": 2}},
        "conditions": [{"name": "near", "language": {"distance_mean": 1.0}},
                       {"name": "far_long", "language": {"distance_mean": 6.0},
                        "rescam": {"iterative": {"iterations": 5}}}]})


def test_conditions_repeat_the_grid_with_their_settings(tmp_path):
    exp = _conditions_exp(trials=2)
    assert len(cells(exp)) == 2 * 3 * 2 * 2 and cells(exp)[:4] == [
        Cell("baseline", 3, 0, "near"), Cell("mi", 3, 0, "near"), Cell("truewords", 3, 0, "near"),
        Cell("baseline", 3, 0, "far_long")]
    table = _run(exp, tmp_path / "a", trials=1)
    assert len(table) == 12 and set(table["condition"]) == {"near", "far_long"}
    by = table.groupby("condition")
    assert by["iterations"].unique().to_dict() == {"far_long": [5], "near": [2]}
    assert by["distance_mean"].unique().to_dict() == {"far_long": [6.0], "near": [1.0]}
    # seeds ignore the condition: the same cell under two conditions is a paired comparison
    assert by["seed"].apply(sorted).loc["near"] == by["seed"].apply(sorted).loc["far_long"]
    first = (tmp_path / "a/trials.jsonl").read_text()
    table = _run(exp, tmp_path / "a")                                   # resume to 2 trials
    assert len(table) == 24 and (tmp_path / "a/trials.jsonl").read_text().startswith(first)
    (tmp_path / "x.toml").write_text(experiment_to_toml(exp))
    assert load_experiment(tmp_path / "x.toml") == exp
    only = run_grid(exp, tmp_path / "b", workers=1, progress=False, trial_fn=fake_trial, conditions=["near"])
    assert set(only["condition"]) == {"near"} and len(only) == 12


@pytest.mark.parametrize("conditions, expected", [
    ([{"name": "a"}, {"name": "a"}], "conditions: duplicate values ['a']"),
    ([{"name": "bad", "rescam": {"inference": {"num_warmup": -1}}}], "conditions[0] (bad): inference.num_warmup"),
    ([{"name": "bad", "language": {"distance_sd": 0.0}}], "conditions[0] (bad): distance_sd"),
    ([{"name": "x", "seed": 1}], "conditions.0.seed: unknown key"),
])
def test_condition_errors_name_the_condition_and_key(conditions, expected):
    with pytest.raises(ConfigError) as err:
        experiment_from_dict({"experiment": _table(), "conditions": conditions})
    assert expected in str(err.value), str(err.value)


def test_settings_refuse_a_condition_the_grid_does_not_run():
    """A script given no condition for a config with conditions used to get the base settings,
    which no row of that grid was run with (a list_selection run of experiment2_block_beam then
    reproduced none of its rows); now it is told the names."""
    exp = _conditions_exp(trials=1)
    assert exp.settings("far_long")[0].iterative.iterations == 5
    with pytest.raises(ValueError, match="condition: no condition was given; .* has near, far_long"):
        exp.settings("")
    with pytest.raises(ValueError, match="condition: 'farlong' is not one of its conditions"):
        exp.settings("farlong")
    plain = load_experiment(REPO / "configs/experiment1_smoke.toml")
    assert plain.settings("") == (plain.rescam, plain.language)
    with pytest.raises(ValueError, match="has no conditions"):
        plain.settings("near")


def test_appendix_b_config():
    exp = load_experiment(REPO / "configs/appendixB.toml")
    assert (exp.experiment.methods, exp.experiment.candidates, exp.experiment.trials) == (["rescam"], [3], 10)
    assert len(exp.conditions) == 20 and len(cells(exp)) == 200
    got = {(lang.distance_mean, cfg.inference.num_warmup, cfg.inference.num_samples)
           for cfg, lang in (exp.settings(c.name) for c in exp.conditions)}
    assert got == {(float(d), w, n) for d in range(1, 11) for w, n in ((50, 100), (500, 1000))}
    cfg, _ = exp.settings("d03_mh1000")       # everything else is the paper's
    assert cfg.priors == RescamConfig().priors and cfg.iterative == RescamConfig().iterative


# --- cells and seeds ----------------------------------------------------------------------------

def test_cell_order_interleaves_methods_within_j():
    got = cells(_exp(trials=2))
    assert got[:6] == [Cell("baseline", 3, 0), Cell("mi", 3, 0), Cell("truewords", 3, 0),
                       Cell("baseline", 3, 1), Cell("mi", 3, 1), Cell("truewords", 3, 1)]
    assert got[6] == Cell("baseline", 5, 0) and len(got) == len(set(got)) == 12


def test_first_trial_runs_later_trials_with_their_own_seeds(tmp_path):
    """A grid of first_trial = 2 runs trials 2-3, whose rows (seeds and all) equal trials 2-3 of a
    grid that starts at 0; the report's planned grid reads the same range."""
    from rescam.evaluation.report import planned_grid
    later = _exp(trials=2, first_trial=2)
    assert [c.trial for c in cells(later)][:3] == [2, 2, 2] and {c.trial for c in cells(later)} == {2, 3}
    whole = _run(_exp(trials=4), tmp_path / "whole")
    part = _run(later, tmp_path / "part")
    assert sorted(part["trial"].unique()) == [2, 3]
    same = whole[whole["trial"] >= 2].drop(columns=["seconds", "phase_seconds"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(part.drop(columns=["seconds", "phase_seconds"]).reset_index(drop=True), same)
    assert planned_grid(tmp_path / "part")[2] == [2, 3]
    with pytest.raises(ConfigError, match="experiment.first_trial"):
        _exp(first_trial=-1)


def test_seeds_are_stable_paired_and_distinct():
    assert (trial_seed(0, "rescam", 3, 0), data_seed(0, 3, 0)) == (1847579642, 1493495744)
    grid = cells(load_experiment(REPO / "configs/experiment1.toml"))
    assert len({trial_seed(0, *c[:3]) for c in grid}) == len(grid)
    assert len({data_seed(0, c.n_candidates, c.trial) for c in grid}) == 5 * 50
    assert data_seed(0, 3, 7) != data_seed(1, 3, 7) and trial_seed(0, "mi", 3, 7) != trial_seed(0, "clm", 3, 7)


# --- resume, failures, mismatch -----------------------------------------------------------------

def test_resume_skips_finished_rows(tmp_path):
    _run(_exp(), tmp_path / "ref")
    _run(_exp(), tmp_path / "a", trials=1)
    first = (tmp_path / "a/trials.jsonl").read_text()
    table = _run(_exp(), tmp_path / "a")
    text = (tmp_path / "a/trials.jsonl").read_text()
    assert text.startswith(first) and len(text.splitlines()) == len(table) == 18
    _same_tables(tmp_path / "a", tmp_path / "ref")
    assert (tmp_path / "a/table.csv").read_text() != (tmp_path / "ref/table.csv").read_text()  # timings only
    assert table["iterations"].eq(2).all() and table["concept_sizes"].map(len).eq(4).all()


def test_cut_last_line_is_dropped(tmp_path):
    _run(_exp(), tmp_path / "ref")
    _run(_exp(), tmp_path / "a")
    path = tmp_path / "a/trials.jsonl"
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-3]) + "\n" + lines[-3][:25])       # SIGKILL mid-write
    assert len(read_rows(tmp_path / "a")) == 15
    _run(_exp(), tmp_path / "a")
    assert len(read_rows(tmp_path / "a")) == len(path.read_text().splitlines()) == 18
    _same_tables(tmp_path / "a", tmp_path / "ref")
    path.write_text("garbage\n" + path.read_text())
    with pytest.raises(ValueError, match="trials.jsonl:1: malformed row"):
        read_rows(tmp_path / "a")


def test_failed_trial_is_recorded_and_retried(tmp_path, monkeypatch):
    monkeypatch.setenv("GRID_TEST_FAIL", "mi:5:1")
    table = _run(_exp(), tmp_path / "a")
    assert len(table) == 17 and ("mi", 5, 1) not in {(r["method"], r["n_candidates"], r["trial"])
                                                      for r in read_rows(tmp_path / "a")}
    (fail,) = [json.loads(line) for line in (tmp_path / "a/failures.jsonl").read_text().splitlines()]
    assert [fail[k] for k in ("method", "n_candidates", "trial", "seed")] == ["mi", 5, 1, trial_seed(0, "mi", 5, 1)]
    assert fail["error"] == "RuntimeError: injected failure" and "fake_trial" in fail["traceback"]
    assert json.loads((tmp_path / "a/progress.json").read_text())["failed"] == 1
    monkeypatch.delenv("GRID_TEST_FAIL")
    _run(_exp(), tmp_path / "a")
    _run(_exp(), tmp_path / "ref")
    _same_tables(tmp_path / "a", tmp_path / "ref")


def test_other_experiment_refused_unless_forced(tmp_path):
    _run(_exp(), tmp_path / "a")
    differ = r"differs in experiment.base_seed, rescam.iterative.iterations\);.*--force"
    with pytest.raises(ConfigError, match=differ):
        run_grid(experiment_from_dict({"experiment": _table(base_seed=1)}), tmp_path / "a", workers=1,
                 progress=False, trial_fn=fake_trial)
    assert len(_run(_exp(trials=4), tmp_path / "a")) == 24                  # trials may change
    assert len(_run(_exp(methods=["clm"]), tmp_path / "a", force=True)) == 30


def test_cli_errors_and_exit_codes(tmp_path, monkeypatch):
    res = runner.invoke(app, ["experiment", "--help"])
    assert res.exit_code == 0 and "--scheduler" in res.output
    bad = _write(tmp_path / "bad.toml", methods=["nope"])
    res = runner.invoke(app, ["experiment", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and res.output.startswith("error: ") and "experiment.methods.0" in res.output
    assert not (tmp_path / "o").exists()
    monkeypatch.setenv(TRIAL_FN_ENV, "_grid_trials:fake_trial")
    monkeypatch.setenv("GRID_TEST_FAIL", "baseline:3:0")
    good = _write(tmp_path / "good.toml")
    res = runner.invoke(app, ["experiment", str(good), "--out", str(tmp_path / "o"), "--workers", "1",
                              "--no-progress"])
    assert res.exit_code == 1 and "1 of 18 trials not finished" in res.output and "truewords" in res.output
    monkeypatch.delenv("GRID_TEST_FAIL")
    res = runner.invoke(app, ["experiment", str(good), "--out", str(tmp_path / "o"), "--workers", "1",
                              "--no-progress", "--trials", "4"])
    assert res.exit_code == 0 and "baseline     3    4" in res.output
    res = runner.invoke(app, ["experiment", str(good), "--out", str(tmp_path / "o"), "--workers", "0"])
    assert res.exit_code == 2 and "workers: must be >= 1" in res.output


# --- Dask and processes -------------------------------------------------------------------------

def test_dask_gives_the_local_table(tmp_path):
    from distributed import Client, LocalCluster

    _run(_exp(), tmp_path / "local")
    with LocalCluster(n_workers=2, processes=False, threads_per_worker=1, dashboard_address=None) as cluster:
        run_grid(_exp(), tmp_path / "address", scheduler=cluster.scheduler_address, progress=False,
                 trial_fn=fake_trial)
        with Client(cluster) as client:
            run_grid(_exp(), tmp_path / "client", scheduler=client, progress=False, trial_fn=fake_trial)
            assert client.status == "running"                      # a caller's client stays open
    _same_tables(tmp_path / "address", tmp_path / "local")
    _same_tables(tmp_path / "client", tmp_path / "local")


def _stat(pid: int) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def _children(pid: int) -> list[int]:
    stats = {int(p.name): _stat(int(p.name)) for p in Path("/proc").iterdir() if p.name.isdigit()}
    return [child for child, st in stats.items() if st and int(st[1]) == pid]


def _alive(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[0] != "Z"


def _rows(out: Path) -> int:
    path = out / "trials.jsonl"
    return len(path.read_text().splitlines()) if path.exists() else 0


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_sigkill_leaves_no_workers_and_resumes(tmp_path):
    """Killed while both workers are in a 120 s trial: they must exit at once, not finish it."""
    config = _write(tmp_path / "grid.toml", methods=["baseline", "mi"], trials=4)      # 16 cells
    out = tmp_path / "out"
    env = {**os.environ, TRIAL_FN_ENV: "_grid_trials:slow_trial",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")]))}
    cmd = [sys.executable, "-m", "rescam.cli", "experiment", str(config), "--out", str(out), "--workers", "2",
           "--no-progress"]
    with open(tmp_path / "log1", "w") as log:
        proc = subprocess.Popen(cmd, env={**env, "GRID_TEST_SLEEP": "120"}, stdout=log, stderr=log)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while _rows(out) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, (tmp_path / "log1").read_text()
            time.sleep(0.05)
        time.sleep(0.5)                               # both workers are in trial 1 now
        workers = _children(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert len(workers) >= 2 and _rows(out) == 2
        deadline = time.monotonic() + 10
        while any(map(_alive, workers)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [w for w in workers if _alive(w)], "workers outlived their parent"
    finally:
        for pid in [proc.pid, *workers]:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
    subprocess.run(cmd, env=env, check=True, timeout=300, capture_output=True)
    _run(load_experiment(config), tmp_path / "ref")
    assert len(read_rows(out)) == _rows(out) == 16
    _same_tables(out, tmp_path / "ref")


# --- one real grid ------------------------------------------------------------------------------

def test_smoke_grid_end_to_end(tmp_path, monkeypatch):
    """configs/experiment1_smoke.toml with the real run_trial (JAX; ~25 s with a warm compile cache)."""
    monkeypatch.delenv(TRIAL_FN_ENV, raising=False)
    res = runner.invoke(app, ["experiment", str(REPO / "configs/experiment1_smoke.toml"), "--out",
                              str(tmp_path), "--workers", "1", "--no-progress"])
    assert res.exit_code == 0, res.output
    rows = read_rows(tmp_path)
    assert sorted((r["method"], r["n_candidates"], r["trial"]) for r in rows) == [
        ("baseline", 3, 0), ("baseline", 3, 1), ("truewords", 3, 0), ("truewords", 3, 1)]
    assert all(-1 <= r["ari"] <= 1 and 0 <= r["reference_accuracy"] <= 1 for r in rows)
    assert all(r["data_seed"] == data_seed(0, 3, r["trial"]) for r in rows)
    assert all(r["machine"]["cpu"] and r["machine"]["jax"] and r["machine"]["cores"] >= 1 for r in rows)
    truewords = [r for r in rows if r["method"] == "truewords"]
    assert all(r["iteration_words"] == [] for r in truewords)
    assert "truewords" in res.output and len(pd.read_csv(tmp_path / "table.csv")) == 4


def test_sub_grid_runs_only_its_cells_and_the_full_grid_completes_it(tmp_path):
    """--candidates / --method: a sub-grid into the same directory; the full grid then skips it and
    ends with the same table as a grid run in one go."""
    exp = _exp()
    sub = _run(exp, tmp_path / "a", candidates=[5], methods=["mi"])
    assert sorted(set(zip(sub["method"], sub["n_candidates"]))) == [("mi", 5)] and len(sub) == 3
    _run(exp, tmp_path / "a")
    _run(exp, tmp_path / "b")
    _same_tables(tmp_path / "a", tmp_path / "b")
    with pytest.raises(ValueError, match=r"candidates: \[7\] not in the experiment's candidates \[3, 5\]"):
        _run(exp, tmp_path / "c", candidates=[7])
    res = runner.invoke(app, ["experiment", str(_write(tmp_path / "g.toml")), "--out", str(tmp_path / "d"),
                              "--candidates", "3", "--method", "truewords", "--workers", "1", "--no-progress"],
                        env={TRIAL_FN_ENV: "_grid_trials:fake_trial"})
    assert res.exit_code == 0, res.output
    assert {(r["method"], r["n_candidates"]) for r in read_rows(tmp_path / "d")} == {("truewords", 3)}


class _FakePool:
    """Runs each trial at submit; after ``refuse_after`` submits it refuses, as a ProcessPoolExecutor
    does once a worker has died and its management thread has marked the pool broken."""

    def __init__(self, refuse_after=None):
        self.refuse_after, self.submitted, self.shut = refuse_after, 0, False

    def submit(self, fn, **kwargs):
        if self.refuse_after is not None and self.submitted >= self.refuse_after:
            raise BrokenProcessPool("a child process terminated abruptly")
        self.submitted += 1
        fut = Future()
        fut.set_result(fn(**kwargs))
        return fut

    def shutdown(self, cancel_futures=False):
        self.shut = True


def test_a_pool_that_breaks_between_waits_takes_no_trial_with_it(monkeypatch):
    """The race behind a flaky CI run: a worker dies after the last wait() returned, so the next
    submit itself raises BrokenProcessPool. The unstarted trial must go to a fresh pool, not end
    the grid."""
    import rescam.grid as grid

    pools = [_FakePool(refuse_after=1), _FakePool()]
    made = []
    monkeypatch.setattr(grid, "_new_pool", lambda workers: made.append(pools[len(made)]) or made[-1])
    jobs = [(Cell("mi", 3, t), {"x": t}) for t in range(4)]
    out = list(grid._local_pool(lambda x: 10 * x, jobs, workers=2))
    assert sorted((cell.trial, fut.result()) for cell, fut in out) == [(0, 0), (1, 10), (2, 20), (3, 30)]
    assert len(made) == 2 and made[0].shut and made[0].submitted == 1 and made[1].submitted == 3


def test_a_dying_worker_fails_only_the_trials_in_flight(tmp_path, monkeypatch):
    """A worker killed mid-trial (e.g. by the OOM killer) breaks its pool: the trials then in flight
    are recorded as failed, a fresh pool runs the rest, and a rerun completes the grid."""
    from _grid_trials import crash_trial

    monkeypatch.setenv("GRID_TEST_CRASH", "mi:3:1")
    exp = _exp()
    run_grid(exp, tmp_path / "a", workers=2, progress=False, trial_fn=crash_trial)
    failed = {(f["method"], f["n_candidates"], f["trial"])
              for f in map(json.loads, (tmp_path / "a" / "failures.jsonl").read_text().splitlines())}
    assert ("mi", 3, 1) in failed and len(failed) <= 2          # the crash and at most its neighbour
    assert len(read_rows(tmp_path / "a")) == len(cells(exp)) - len(failed)
    monkeypatch.delenv("GRID_TEST_CRASH")
    run_grid(exp, tmp_path / "a", workers=2, progress=False, trial_fn=crash_trial)
    _run(exp, tmp_path / "b")
    _same_tables(tmp_path / "a", tmp_path / "b")


def test_baseline_must_name_a_condition_and_does_not_block_a_resume(tmp_path):
    from rescam.grid import _check_stored, experiment_from_dict, experiment_to_toml
    data = {"experiment": {"name": "x", "methods": ["rescam"], "candidates": [3], "trials": 1},
            "conditions": [{"name": "paper"}, {"name": "plugin", "rescam": {"iterative": {"selection": "plugin"}}}]}
    exp = experiment_from_dict(data)
    assert exp.experiment.baseline is None
    with pytest.raises(ConfigError, match=r"experiment.baseline: 'papr' is not one of the \[\[conditions\]\] "
                                          r"\('paper', 'plugin'\)"):
        experiment_from_dict({**data, "experiment": {**data["experiment"], "baseline": "papr"}})
    named = experiment_from_dict({**data, "experiment": {**data["experiment"], "baseline": "paper"}})
    assert 'baseline = "paper"' in experiment_to_toml(named)
    # results stored without a baseline resume under a config that names one: it changes only the report
    (tmp_path / "experiment.toml").write_text(experiment_to_toml(exp))
    _check_stored(tmp_path, named, force=False)


def test_resume_warns_about_keys_the_stored_experiment_lacks(tmp_path):
    """A stored experiment.toml written before a config key existed loads with today's default, so
    the resume check cannot compare it: the resume says which keys and defaults it assumes."""
    import warnings

    from rescam.grid import _check_stored, experiment_from_dict, experiment_to_toml
    exp = experiment_from_dict({"experiment": {"name": "x", "methods": ["rescam+o"], "candidates": [3], "trials": 1}})
    text = experiment_to_toml(exp)
    (tmp_path / "experiment.toml").write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _check_stored(tmp_path, exp, force=False)                 # a complete file: no warning
    old = text.replace("role_moves = true\n", "").replace("block_moves = 0\n", "")
    assert old != text and "role_moves" not in old
    (tmp_path / "experiment.toml").write_text(old)
    with pytest.warns(UserWarning, match=r"no value for rescam\.inference\.role_moves = true, "
                                         r"rescam\.segmentation\.block_moves = 0 "):
        _check_stored(tmp_path, exp, force=False)
