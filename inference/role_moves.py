"""Role-exchange Metropolis-Hastings moves of ReSCAM+O: every scene's word roles exchanged at once.

Each utterance of ReSCAM+O has three word roles: the location word at z^R_n (drawn from
phi_{C^R_n}, eq. 20), the object word at z^O_n (phi^O_{C^O_n}, eq. 21) and the concept-independent
words elsewhere (psi, eq. 12). The sweep of :mod:`.conditionals_o` redraws each scene's positions
given phi, phi^O and psi, so a chain whose roles are exchanged across the scenes (the location word
read as the object word in every scene, or as a carrier word) stays so: leaving that state means
moving one scene at a time against distributions fitted to the others. When the two readings are
close in probability, as under symmetric priors (``tests/test_sbc_o.py``), this is a mixing failure.

Each move here proposes one exchange for **all scenes at once**, with phi, phi^O and psi summed out
(their Dirichlet priors, eqs. 11, 12, 22, are conjugate to the word counts):

- ``location <-> object``: z^R_n <-> z^O_n in every scene that has an object word;
- ``location <-> other``: z^R_n moves to a uniformly chosen concept-independent position of its
  scene, whose word becomes concept-independent in turn;
- ``object <-> other``: the same for z^O_n.

The proposals are symmetric (an exchange is its own reverse, and a scene's number of
concept-independent positions is the same before and after), and the prior of (z^R, z^O) is uniform
over the admissible pairs (eqs. 13, 23), so the acceptance ratio is the ratio of the collapsed word
likelihoods :func:`log_collapsed_words`. Nothing else of the model reads z^R, z^O.

Because phi, phi^O and psi are summed out, the move is exact only if they are redrawn from their
conditionals before anything conditions on them (van Dyk & Park 2008, partially collapsed Gibbs).
:class:`~rescam.inference.kernel_o.ReSCAMOGibbs` therefore runs the moves first in its sweep, and the
sweep's conjugate draws of phi, psi (eqs. 11-12) and phi^O (eq. 22) follow at once
(``inference.role_moves``; on by default).

References: Sagara et al., section 4.2 (eqs. 20-23); van Dyk & Park (2008), *Partially collapsed
Gibbs samplers*, JASA 103; Jasra, Holmes & Stephens (2005), *Markov chain Monte Carlo methods and
the label switching problem* (moves between symmetric modes).

**Example**

.. doctest::

    >>> import jax, jax.numpy as jnp
    >>> from rescam.config import load_config
    >>> from rescam.models.rescam import Hyper
    >>> from rescam.inference.conditionals_o import DataO
    >>> from rescam.inference.role_moves import exchange_roles
    >>> words = jnp.array([[0, 1, 3]] * 4)                              # 4 scenes, 3 words each
    >>> data = DataO(None, None, None, words, jnp.ones((4, 3), bool), None)
    >>> sites = dict(C=jnp.zeros(4, jnp.int32), C_O=jnp.zeros(4, jnp.int32),
    ...              z=jnp.full(4, 1, jnp.int32), z_O=jnp.zeros(4, jnp.int32))
    >>> new, accepted = exchange_roles(jax.random.PRNGKey(0), data, sites, Hyper(load_config(), 4))
    >>> accepted.shape                                               # one flag per move
    (3,)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from rescam.models.distributions import dirichlet_multinomial_logp, inverse_cdf_categorical
from rescam.models.rescam import Hyper

from .conditionals import phi_concentration, psi_concentration
from .conditionals_o import DataO, as_data, object_word_counts, object_word_mask

__all__ = ["MOVES", "role_counts", "log_collapsed_words", "propose_exchange",
           "exchange_roles"]

MOVES = ("location_object", "location_other", "object_other")


def role_counts(data: DataO, c, c_o, z, z_o, hyper: Hyper):
    """Word counts of the three roles, the same counts the sweep's conjugate draws use: location
    words per concept [S, V] (eq. 11), object words per category [K, V] (eq. 22) and every other
    word [V] (eq. 12)."""
    s, k, v = hyper.s_max, hyper.cfg.priors.objects.categories, hyper.vocab_size
    loc = phi_concentration(as_data(data), c, z, s, v, 0.0)
    obj = object_word_counts(data, c_o, z, z_o, k, v)
    rest = psi_concentration(as_data(object_word_mask(data, z, z_o)), z, 0.0, v)
    return loc, obj, rest


def log_collapsed_words(data: DataO, c, c_o, z, z_o, hyper: Hyper):
    """log p(w | C^R, C^O, z^R, z^O) with phi, phi^O and psi summed out (eqs. 11-12, 20-22)."""
    pr = hyper.cfg.priors
    loc, obj, rest = role_counts(data, c, c_o, z, z_o, hyper)
    return (jnp.sum(dirichlet_multinomial_logp(loc, pr.words.beta_R))
            + jnp.sum(dirichlet_multinomial_logp(obj, pr.objects.beta_O))
            + dirichlet_multinomial_logp(rest, pr.words.beta_psi))


def _random_other_position(key, word_mask, z, z_o):
    """A uniformly chosen concept-independent position of each scene, and whether it has one."""
    pos = jnp.arange(word_mask.shape[1])
    other = word_mask & (pos != z[:, None]) & (pos != z_o[:, None])
    pick = inverse_cdf_categorical(jax.random.uniform(key, z.shape), jnp.where(other, 0.0, -jnp.inf))
    return pick, jnp.any(other, axis=1)


def propose_exchange(key, word_mask, z, z_o, move: int):
    """The proposal of move ``MOVES[move]`` (a Python int): new (z^R, z^O) for every scene. Scenes
    without the roles the move needs (no object word, no other position) keep theirs."""
    has_object = z_o != z
    if move == 0:
        return jnp.where(has_object, z_o, z), jnp.where(has_object, z, z_o)
    pick, ok = _random_other_position(key, word_mask, z, z_o)
    if move == 1:
        new_z = jnp.where(ok, pick, z)
        return new_z, jnp.where(has_object, z_o, new_z)   # one-word scenes keep z^O = z^R
    return z, jnp.where(ok & has_object, pick, z_o)


def exchange_roles(key, data, sites: dict, hyper: Hyper):
    """The three moves of the module docstring in turn, each accepted or rejected for all scenes
    together. Returns the sites with new z, z_O and the acceptance flag of each move [3]. phi,
    phi^O and psi are left as they were: the caller must redraw them next (module docstring)."""
    c, c_o = sites["C"], sites["C_O"]
    z, z_o = sites["z"], sites["z_O"]
    current = log_collapsed_words(data, c, c_o, z, z_o, hyper)
    flags = []
    for move, k in enumerate(jax.random.split(key, len(MOVES))):
        k_prop, k_acc = jax.random.split(k)
        new_z, new_o = propose_exchange(k_prop, data.word_mask, z, z_o, move)
        proposed = log_collapsed_words(data, c, c_o, new_z, new_o, hyper)
        accept = jnp.log(jax.random.uniform(k_acc)) < proposed - current
        z, z_o = jnp.where(accept, new_z, z), jnp.where(accept, new_o, z_o)
        current = jnp.where(accept, proposed, current)
        flags.append(accept)
    return dict(sites, z=z.astype(jnp.int32), z_O=z_o.astype(jnp.int32)), jnp.stack(flags)
