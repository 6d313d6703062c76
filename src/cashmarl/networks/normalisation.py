"""Running mean and variance of a stream of batches, for normalising value targets and observations.

MAPPO's value normalisation (Yu et al. 2022, §"Value normalization") keeps running statistics of the value targets,
trains the critic on targets standardised by them and de-standardises its outputs for GAE. Without it the critic's
*clipped* value loss can move a prediction by at most ``clip_eps`` per update, so on returns of tens (Mining's
drop-off reward is 10 per delivery) the critic lags far behind and the advantages are mostly noise
(docs/learning.md). MAPPO's observation normalisation (``algorithm.observation_normalisation``) keeps per-feature
statistics of the actor's inputs, which the agent network applies (:mod:`cashmarl.networks.agents`); this module
sits in the networks layer so that both can use it.

The statistics are merged batch by batch with Chan et al.'s parallel formula, so after any sequence of updates they
equal the mean and (population) variance of every value seen so far, whatever the batch sizes; they are a pytree
(a ``flax.struct`` dataclass), carried in the training state and checkpointed with it.

References:
  Chan, Golub, LeVeque, "Updating Formulae and a Pairwise Algorithm for Computing Sample Variances", 1979.
  Yu et al., "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games", NeurIPS 2022.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

_EPSILON = 1e-8


@struct.dataclass
class RunningMeanStd:
    """Mean, population variance and count of every value seen (scalars for a scalar stream)."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array

    @classmethod
    def create(cls, shape: tuple[int, ...] = ()) -> "RunningMeanStd":
        """No data yet: mean 0, variance 1 (so :meth:`normalise` is the identity), count 0.

        ``shape`` is the shape of one sample: ``()`` for a scalar stream (value targets), ``(F,)`` for per-feature
        statistics of F-wide vectors (observations)."""
        shape = tuple(shape)
        return cls(mean=jnp.zeros(shape, jnp.float32), var=jnp.ones(shape, jnp.float32),
                   count=jnp.zeros((), jnp.float32))

    def update(self, values: jax.Array) -> "RunningMeanStd":
        """The statistics of everything seen so far plus every sample in ``values``: any leading axes, trailing
        axes the sample shape (a scalar stream takes every element as a sample)."""
        sample_shape = self.mean.shape
        values = jnp.asarray(values, jnp.float32)
        if sample_shape and values.shape[values.ndim - len(sample_shape):] != sample_shape:
            raise ValueError(f"values of shape {values.shape} do not end in the sample shape {sample_shape}")
        values = values.reshape((-1,) + sample_shape)
        batch_count = jnp.asarray(values.shape[0], jnp.float32)
        batch_mean = values.mean(axis=0)
        batch_var = values.var(axis=0)
        total = self.count + batch_count
        delta = batch_mean - self.mean
        mean = self.mean + delta * batch_count / total
        # With count 0 the old variance (1, a placeholder) carries no weight.
        m2 = self.var * self.count + batch_var * batch_count + jnp.square(delta) * self.count * batch_count / total
        return RunningMeanStd(mean=mean, var=m2 / total, count=total)

    @property
    def std(self) -> jax.Array:
        return jnp.sqrt(self.var + _EPSILON)

    def normalise(self, values: jax.Array) -> jax.Array:
        """``(values − mean) / std``."""
        return (values - self.mean) / self.std

    def denormalise(self, values: jax.Array) -> jax.Array:
        """The inverse of :meth:`normalise`: ``values · std + mean``."""
        return values * self.std + self.mean


__all__ = ["RunningMeanStd"]
