"""The jitted driver (fit(..., driver="scan")) is numpyro.infer.MCMC with our kernel, only faster.

Algorithm 1 fits 21 times per trial, and MCMC.run lowers its sampling loop anew on every call
(about 1 s, more than the sweeps of a one-list fit), so the procedure runs the same kernel through
``run_chains``. That is only allowed if it draws exactly what MCMC draws: same key splitting, same
init, same sweeps. These tests compare every site and kernel statistic bit for bit, for one chain
and several, one word list and several, and check that a second fit of the same shapes is not
traced again (the reason the driver exists)."""

import numpy as np
import pytest

from rescam.config import load_config
from rescam.inference.fit import fit, run_chains
from rescam.inference.iterative import padded_arrays
from rescam.scenes.simulate import simulate_experiment1


@pytest.fixture(scope="module")
def data():
    scenes = simulate_experiment1(3, seed=11, per_concept=4)
    words = [sc.utterance.transcript.split() for sc in scenes.scenes]
    shuffled = [ws[::-1] for ws in words]               # a second list: same words, other order
    return scenes.to_arrays(), [words, shuffled]


def _cfg(chains):
    return load_config(overrides={"inference": {"num_chains": chains, "num_warmup": 6, "num_samples": 7}})


def _assert_same(a, b):
    assert a.samples.keys() == b.samples.keys() and a.stats.keys() == b.stats.keys()
    for k in a.samples:
        assert a.samples[k].shape == b.samples[k].shape, k
        np.testing.assert_array_equal(a.samples[k], b.samples[k], err_msg=k)
    for k in a.stats:
        np.testing.assert_array_equal(a.stats[k], b.stats[k], err_msg=k)


@pytest.mark.parametrize("chains", [3])   # MCMC splits the key into chains
def test_scan_driver_draws_what_mcmc_draws_one_list(data, chains):
    arrays, _ = data
    cfg = _cfg(chains)
    _assert_same(fit(arrays, cfg, seed=5), fit(arrays, cfg, seed=5, driver="scan"))


@pytest.mark.parametrize("chains", [1])   # one chain: MCMC keeps the key whole
def test_scan_driver_draws_what_mcmc_draws_several_lists(data, chains):
    arrays, lists = data
    cfg = _cfg(chains)
    ids, mask, vocabs = padded_arrays(lists, cfg)
    kw = dict(words=ids, word_mask=mask, vocab_size=len(vocabs[0]), seed=2)
    a, b = fit(arrays, cfg, **kw), fit(arrays, cfg, driver="scan", **kw)
    assert b.n_lists == 2 and b.samples["C"].shape[:3] == (chains, 7, 2)
    _assert_same(a, b)


def test_scan_driver_traces_once_per_shape(data):
    arrays, _ = data
    cfg = _cfg(3)
    fit(arrays, cfg, seed=0, driver="scan")
    before = run_chains._cache_size()
    other = fit(arrays, cfg, seed=1, driver="scan")          # new key, same shapes: no new trace
    assert run_chains._cache_size() == before
    assert not np.array_equal(other.samples["C"], fit(arrays, cfg, seed=0, driver="scan").samples["C"])


def test_unknown_driver_names_the_field(data):
    with pytest.raises(ValueError, match="driver"):
        fit(data[0], _cfg(1), driver="hmc")

