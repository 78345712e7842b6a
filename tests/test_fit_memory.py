"""fit() keeps the process under vm.max_map_count (inference.fit._bound_memory_maps).

Every MCMC.run loads its compiled loop anew and JAX keeps the old ones (about a thousand memory
mappings each); a grid worker died of it ("LLVM compilation error: Cannot allocate memory") in
its third Algorithm 1 trial. This checks that the mappings stop growing once the bound is hit."""

import sys

import numpy as np
import pytest

import rescam.inference.fit as fit_module
from rescam.config import load_config
from rescam.scenes.simulate import simulate_experiment1

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc/self/maps is Linux-only")


def _maps() -> int:
    with open("/proc/self/maps") as f:
        return sum(1 for _ in f)


def _fits(arrays, cfg, n=3) -> list[int]:
    counts = []
    for seed in range(n):
        fit_module.fit(arrays, cfg, seed=seed)
        counts.append(_maps())
    return counts


def test_memory_maps_stay_bounded_across_fits(monkeypatch):
    cfg = load_config(overrides={"inference": {"num_chains": 1, "num_warmup": 5, "num_samples": 5}})
    arrays = simulate_experiment1(2, seed=0, per_concept=3).to_arrays()
    bound = fit_module._bound_memory_maps
    monkeypatch.setattr(fit_module, "_bound_memory_maps", lambda: None)
    grows = _fits(arrays, cfg)
    assert grows[-1] - grows[0] > 500, grows                 # the leak the bound is for
    monkeypatch.setattr(fit_module, "_bound_memory_maps", lambda: bound(share=0.0))   # clear every time
    bounded = _fits(arrays, cfg)
    assert max(bounded) - min(bounded) < 200, bounded
    # clearing the caches does not change the draws
    a = fit_module.fit(arrays, cfg, seed=0).samples["mu"]
    monkeypatch.setattr(fit_module, "_bound_memory_maps", lambda: None)
    np.testing.assert_array_equal(a, fit_module.fit(arrays, cfg, seed=0).samples["mu"])
