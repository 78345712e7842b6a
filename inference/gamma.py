"""Vectorised exact Gamma draws (Marsaglia and Tsang 2000), in log space.

Why our own: on CPU, ``jax.random.gamma`` lowers to a ``lax.map`` over the elements, i.e. a
sequential loop with one rejection sampler per element. A ReSCAM sweep draws S x V + V + 1 gammas
per list (phi, psi and lam, eqs. 3-4 and 11-12), and with 10 lists that loop was about three
quarters of the kernel's time (``benchmarks/bench_gamma.py``). Here every element proposes ``rounds`` candidates at
once; the first accepted one is kept, and a ``while_loop`` proposes again, for the whole array,
only while some element has accepted none of them. The result is an exact Gamma(a) draw whatever
``rounds`` is; ``rounds`` only sets how rarely the loop runs (acceptance is >= 0.95 per
proposal, so with 4 rounds about 1 element in 10^5 needs it).

For a < 1 the draw is Gamma(a + 1) * U^(1/a) (Marsaglia and Tsang, section 6), returned as its
logarithm: in float32, U^(1/a) underflows to 0 for a = 0.1 about once in 10^4 draws, the log does
not, so a Dirichlet normalised in log space (:func:`dirichlet_from_log_gamma`) keeps its tiny
components instead of flooring them.

Reference: G. Marsaglia and W. W. Tsang, *A simple method for generating gamma variables*, ACM
TOMS 26(3), 2000.

**Example**

    >>> import jax, jax.numpy as jnp
    >>> from rescam.inference.gamma import log_gamma
    >>> g = jnp.exp(log_gamma(jax.random.PRNGKey(0), jnp.full(20000, 3.0)))
    >>> bool(abs(float(g.mean()) - 3.0) < 0.05)
    True
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

__all__ = ["log_gamma", "dirichlet_from_log_gamma"]


def _propose(key, d, c, shape):
    """One Marsaglia-Tsang proposal per element: (accepted, log of the draw of Gamma(d + 1/3))."""
    k1, k2 = jax.random.split(key)
    x = jax.random.normal(k1, shape, d.dtype)
    log_u = jnp.log(jax.random.uniform(k2, shape, d.dtype, minval=jnp.finfo(d.dtype).tiny))
    t = 1.0 + c * x
    v = t * t * t
    log_v = jnp.log(jnp.where(t > 0, v, 1.0))
    ok = (t > 0) & (log_u < 0.5 * x * x + d - d * v + d * log_v)
    return ok, jnp.log(d) + log_v


def log_gamma(key, a, rounds: int = 4):
    """log of Gamma(a, 1) draws, one per element of ``a`` (a > 0), exact for every ``rounds``.

    An element with a = 0 gives -inf (the point mass at 0); a NaN, negative or infinite ``a`` gives
    NaN, as ``jax.random.gamma`` does (without the guard it would never accept and loop forever)."""
    a = jnp.asarray(a)
    a = a_in = a.astype(jnp.result_type(a, jnp.float32))
    valid = jnp.isfinite(a) & (a > 0)
    a = jnp.where(valid, a, 1.0)
    boost = a < 1.0
    b = jnp.where(boost, a + 1.0, a)
    d = b - 1.0 / 3.0
    c = 1.0 / jnp.sqrt(9.0 * d)
    k_rounds, k_boost, k_loop = jax.random.split(key, 3)
    ok, val = jax.vmap(lambda k: _propose(k, d, c, a.shape))(jax.random.split(k_rounds, rounds))
    first = jnp.argmax(ok, axis=0)                       # the first accepted round
    done = jnp.any(ok, axis=0) | ~valid
    out = jnp.take_along_axis(val, first[None], axis=0)[0]

    def cond(carry):
        return ~jnp.all(carry[1])

    def body(carry):
        key, done, out = carry
        key, k = jax.random.split(key)
        ok, val = _propose(k, d, c, a.shape)
        return key, done | ok, jnp.where(done, out, val)

    _, _, out = lax.while_loop(cond, body, (k_loop, done, out))
    u = jax.random.uniform(k_boost, a.shape, a.dtype, minval=jnp.finfo(a.dtype).tiny)
    out = jnp.where(boost, out + jnp.log(u) / a, out)
    return jnp.where(valid, out, jnp.where(a_in == 0, -jnp.inf, jnp.nan))


def dirichlet_from_log_gamma(log_g, axis: int = -1):
    """Dirichlet draws from independent log Gamma(alpha_i) draws along ``axis``."""
    return jnp.exp(log_g - jax.scipy.special.logsumexp(log_g, axis=axis, keepdims=True))
