"""Shared test set-up: the persistent JAX compilation cache (compiles dominate the suite's time)."""

import pytest

import rescam.inference.fit  # noqa: F401  (turns off ArviZ's Numba path, see there)
from rescam.jaxsetup import configure_jax

configure_jax()


@pytest.fixture(scope="session")
def fast_overrides():
    """Short chains for plumbing tests (not for statistics)."""
    return {"inference.num_warmup": 20, "inference.num_samples": 20, "inference.num_chains": 2}
