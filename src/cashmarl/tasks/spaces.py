"""Jittable observation/action spaces with the same interface as JaxMARL's (and gymnax's) spaces.

We keep our own copy so that the core library never imports ``jaxmarl``; the attributes (``n``, ``low``, ``high``,
``shape``, ``dtype``) and methods (``sample``, ``contains``) match JaxMARL's ``Discrete`` and ``Box`` so wrappers
written for JaxMARL accept them.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


class Space:
    """Base class of a jittable space."""

    def sample(self, key: jax.Array) -> jax.Array:
        raise NotImplementedError

    def contains(self, x: jax.Array) -> jax.Array:
        raise NotImplementedError


class Discrete(Space):
    """The integers ``0 … n-1`` (a scalar).

    Args:
      num_categories: ``n``, the number of choices (>= 1).
      dtype: integer dtype of samples.
    """

    def __init__(self, num_categories: int, dtype=jnp.int32):
        if int(num_categories) != num_categories or num_categories < 1:
            raise ValueError(f"num_categories must be a positive integer, got {num_categories!r}")
        self.n = int(num_categories)
        self.shape: tuple[int, ...] = ()
        self.dtype = dtype

    def sample(self, key: jax.Array) -> jax.Array:
        """A uniformly random element."""
        return jax.random.randint(key, self.shape, 0, self.n).astype(self.dtype)

    def contains(self, x: jax.Array) -> jax.Array:
        """Whether ``x`` is an integer in ``[0, n)`` (a boolean array)."""
        x = jnp.asarray(x)
        return jnp.logical_and(jnp.logical_and(x >= 0, x < self.n), x == jnp.round(x))

    def __repr__(self) -> str:
        return f"Discrete({self.n})"


class Box(Space):
    """The box ``[low, high]^shape`` (bounds may be infinite).

    Args:
      low, high: scalar or array bounds (broadcast to ``shape``).
      shape: the shape of an element.
      dtype: float dtype of samples.
    """

    def __init__(self, low, high, shape: tuple[int, ...], dtype=jnp.float32):
        self.low = low
        self.high = high
        self.shape = tuple(int(s) for s in shape)
        self.dtype = dtype
        if np.any(np.asarray(low) > np.asarray(high)):
            raise ValueError(f"Box needs low <= high, got low={low!r}, high={high!r}")

    def sample(self, key: jax.Array) -> jax.Array:
        """A uniform sample; unbounded coordinates are clipped to ``[-1e3, 1e3]`` first (like gymnax's finite draw)."""
        low = jnp.clip(jnp.broadcast_to(jnp.asarray(self.low, self.dtype), self.shape), -1e3, 1e3)
        high = jnp.clip(jnp.broadcast_to(jnp.asarray(self.high, self.dtype), self.shape), -1e3, 1e3)
        return jax.random.uniform(key, self.shape, self.dtype, low, high)

    def contains(self, x: jax.Array) -> jax.Array:
        """Whether ``x`` has the box's shape and lies inside it (a boolean scalar)."""
        x = jnp.asarray(x)
        if x.shape != self.shape:
            return jnp.asarray(False)
        return jnp.all(jnp.logical_and(x >= self.low, x <= self.high))

    def __repr__(self) -> str:
        return f"Box(low={self.low}, high={self.high}, shape={self.shape}, dtype={jnp.dtype(self.dtype).name})"
