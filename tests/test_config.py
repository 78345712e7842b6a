"""Config: the shipped files load, the defaults are the paper's, round trip, prior swaps change the fit."""

from pathlib import Path

import numpy as np
import pytest

from rescam.config import ConfigError, config_to_toml, load_config
from rescam.inference.fit import fit
from rescam.scenes import simulate_experiment1

CONFIGS = Path(__file__).parent.parent / "configs"


def test_default_file_is_the_builtin_default():
    assert load_config(CONFIGS / "default.toml") == load_config()


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_config_loads_and_round_trips(path, tmp_path):
    """Model configs through load_config; experiment grids ([experiment] table) through
    rescam.grid.load_experiment, which also validates the config they name."""
    import tomllib

    from rescam.grid import experiment_to_toml, load_experiment

    out = tmp_path / "again.toml"
    if "experiment" in tomllib.loads(path.read_text()):
        exp = load_experiment(path)
        out.write_text(experiment_to_toml(exp))
        assert load_experiment(out) == exp
        return
    cfg = load_config(path)
    out.write_text(config_to_toml(cfg))
    assert load_config(out) == cfg


def test_paper_hyperparameters():
    p = load_config().priors
    assert (p.distance.mu0, p.distance.lambda0, p.distance.a0, p.distance.b0) == (0.0, 1.0, 1.0, 1.0)
    assert (p.nu.loc, p.nu.concentration, p.kappa.loc, p.kappa.scale) == (0.0, 1.0, 3.0, 0.3)
    assert (p.partition.alpha, p.words.beta_R, p.words.beta_psi) == (1.0, 0.1, 0.1)
    inf = load_config().inference
    assert (inf.num_warmup, inf.num_samples) == (50, 100)


def test_best_words_preset_is_the_measured_setting():
    """configs/best_words.toml is the condition experiment1_block_beam_fast measured (and
    experiment1_block_beam_sweeps' half-sweep one), key for key, and Experiment II's best
    (experiment2_block_beam) is it with the full sweeps, the two-unit substitutions and the role
    moves off, as measured; so the preset's comment quotes numbers of this very setting."""
    from rescam.grid import load_experiment

    best = load_config(CONFIGS / "best_words.toml")
    for name, k in (("experiment1_block_beam_fast", 0), ("experiment1_block_beam_sweeps", 1)):
        exp = load_experiment(CONFIGS / f"{name}.toml")
        assert exp.settings(exp.conditions[k].name)[0] == best, name
    assert best != load_config() and best.iterative.selection == "consensus"
    exp2 = load_experiment(CONFIGS / "experiment2_block_beam.toml")
    (e2,) = exp2.conditions
    expected, default = best.model_dump(), load_config().segmentation
    expected["segmentation"].update(channel_two_edit_units=4, sweeps=default.sweeps, warm_sweeps=default.warm_sweeps)
    expected["inference"]["role_moves"] = False
    assert exp2.settings(e2.name)[0].model_dump() == expected


def test_best_objects_preset_is_the_measured_setting():
    """configs/best_objects.toml is the condition of experiment2_block_beam_objects and of its
    held-out trials, key for key, so the numbers its comment quotes are this preset's."""
    from rescam.grid import load_experiment

    preset = load_config(CONFIGS / "best_objects.toml")
    for name in ("experiment2_block_beam_objects", "experiment2_block_beam_objects_heldout"):
        exp = load_experiment(CONFIGS / f"{name}.toml")
        (cond,) = exp.conditions
        assert exp.settings(cond.name)[0] == preset, name
    assert preset.iterative.final_object_words == 3 and preset.iterative.final_unglue_scope == "lists"
    assert load_config().iterative.final_object_words == 0      # the paper's final by default


def test_eq16_words_preset_is_the_measured_setting():
    """configs/eq16_words.toml is the condition of experiment1_block_beam_eq16_two3 and of its
    held-out trials, key for key, and keeps the paper's selection (eq. 16) and alpha^R (1.0); so
    the numbers docs/algorithm1.md gives for those runs are this preset's."""
    from rescam.grid import load_experiment

    preset = load_config(CONFIGS / "eq16_words.toml")
    for name in ("experiment1_block_beam_eq16_two3", "experiment1_block_beam_eq16_two3_heldout"):
        exp = load_experiment(CONFIGS / f"{name}.toml")
        (cond,) = exp.conditions
        assert exp.settings(cond.name)[0] == preset, name
    paper = load_config()
    assert preset != paper and preset.iterative.selection == paper.iterative.selection == "eq16"
    assert preset.priors.partition == paper.priors.partition and preset.priors.partition.alpha == 1.0
    assert preset.segmentation.channel_two_edit_units == 3


def test_errors_name_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[priors.kappa]\nfamily = 'gamma'\nrate = -1.0\n")
    with pytest.raises(ConfigError, match=r"priors\.kappa\.rate"):
        load_config(bad)
    bad.write_text("[inference\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(bad)
    bad.write_text("[iterative]\nselection = 'max_likelihood'\n")
    with pytest.raises(ConfigError, match=r"iterative\.selection"):
        load_config(bad)
    assert load_config().iterative.selection == "eq16"           # the paper's criterion by default
    bad.write_text("[iterative]\nfinal_unglue_scope = 'all'\n")
    with pytest.raises(ConfigError, match=r"iterative\.final_unglue_scope"):
        load_config(bad)
    bad.write_text("[iterative]\nfinal_object_words = -1\n")
    with pytest.raises(ConfigError, match=r"iterative\.final_object_words"):
        load_config(bad)


def test_swapping_kappa_prior_family_changes_the_fit_without_code():
    """A tight Gamma prior at kappa ~ 200 (mean 200, sd 20) against the default log-normal (~21):
    the data's kappa is 14, so the posterior of kappa must move by an order of magnitude."""
    arrays = simulate_experiment1(3, seed=11).to_arrays()
    short = {"inference.num_warmup": 30, "inference.num_samples": 30, "inference.num_chains": 2}
    base = fit(arrays, load_config(overrides=short))
    tight = fit(arrays, load_config(overrides=dict(short, **{
        "priors.kappa": {"family": "gamma", "concentration": 100.0, "rate": 0.5}})))

    def occupied_kappa(f):
        c, k = f.samples["C"][:, -10:], f.samples["kappa"][:, -10:]
        used = np.take_along_axis(k, c, axis=-1)
        return float(np.median(used))

    assert occupied_kappa(base) < 40 < 120 < occupied_kappa(tight)


def test_setting_reads_json_values_and_names_a_bad_item():
    """``setting`` is the argparse type of the scripts' ``--set``; they build their overrides as
    ``dict(args.set)``."""
    from rescam.config import setting
    got = dict(map(setting, ["max_paths=96", "channel_eps=0.02", "resample_length=true", "units=syllable"]))
    assert got == {"max_paths": 96, "channel_eps": 0.02, "resample_length": True, "units": "syllable"}
    assert load_config(None, {f"segmentation.{k}": v for k, v in got.items()}).segmentation.max_paths == 96
    with pytest.raises(ConfigError, match="'max_paths' is not KEY=VALUE"):
        setting("max_paths")
