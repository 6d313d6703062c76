"""The one way cashmarl builds an optimiser: global-norm clipping, then the optimiser, on flattened parameters.

``optax.flatten`` runs the whole transformation on one concatenated vector instead of leaf by leaf. The numbers are
the same (Adam is elementwise; the global norm is one sum either way), but a 42-leaf CASH actor's clip + Adam step
becomes a handful of ops instead of ~10 per leaf, which MAPPO pays twice per minibatch (16 minibatches per update;
docs/networks.md, "Performance notes").
"""

from __future__ import annotations

import optax


def clipped(optimizer: optax.GradientTransformation, max_grad_norm: float) -> optax.GradientTransformation:
    """``clip_by_global_norm(max_grad_norm)`` then ``optimizer``, on the flattened parameter vector."""
    if not max_grad_norm > 0:
        raise ValueError(f"max_grad_norm={max_grad_norm} must be > 0")
    return optax.flatten(optax.chain(optax.clip_by_global_norm(max_grad_norm), optimizer))
