"""CASH's Hyper Adapter: hypernetworks that generate a robot's decoder layer from its context.

The context of robot i is its "full observation" ``concat(o_i, c_i, C_{/i})`` (task observation, own
capabilities, the observed teammates' capabilities), so the generated weights change with the team and with every
observation (paper §"Method"; policies_and_algorithms.md §2).

References:
  Fu et al., "Capability-Aware Shared Hypernetworks for Flexible Heterogeneous Multi-Robot Coordination",
  CoRL 2025, §Method and Appendix (4-layer hypernetworks, LayerNorm before each ReLU, orthogonal init 0.2/0).
  Ha, Dai, Le, "HyperNetworks", ICLR 2017.
"""

from __future__ import annotations

import flax.linen as nn
import jax.numpy as jnp


def orthogonal_or_zeros(scale: float):
    """``orthogonal(scale)``; for ``scale == 0`` plain zeros (what ``orthogonal(0)`` gives, without the QR)."""
    if scale == 0.0:
        return nn.initializers.zeros_init()
    return nn.initializers.orthogonal(scale)


class HyperNetwork(nn.Module):
    """An MLP ``x -> [Dense(hidden) -> LayerNorm? -> ReLU] x (num_layers - 1) -> Dense(out_dim)``.

    All Dense biases start at 0; LayerNorm is flax's default (eps 1e-6, learnable scale and bias), as in the
    reference ``HyperNetwork`` (policies_and_algorithms.md §2.2).

    Attributes:
      hidden_dim: width of the hidden layers.
      out_dim: width of the output (flattened generated parameters).
      num_layers: number of Dense layers (4 in the paper).
      layer_norm: LayerNorm before each ReLU (the paper's LN ablation switches it off).
      hidden_init_scale: orthogonal init scale of the hidden layers.
      output_init_scale: orthogonal init scale of the output layer (0 gives a zero layer).
    """

    hidden_dim: int
    out_dim: int
    num_layers: int = 4
    layer_norm: bool = True
    hidden_init_scale: float = 0.2
    output_init_scale: float = 0.2

    @nn.compact
    def __call__(self, context: jnp.ndarray) -> jnp.ndarray:
        x = context
        for layer in range(self.num_layers - 1):
            kernel_init = orthogonal_or_zeros(self.hidden_init_scale)
            x = nn.Dense(self.hidden_dim, kernel_init=kernel_init, name=f"hidden_{layer}")(x)
            if self.layer_norm:
                x = nn.LayerNorm(epsilon=1e-6, name=f"layer_norm_{layer}")(x)
            x = nn.relu(x)
        return nn.Dense(self.out_dim, kernel_init=orthogonal_or_zeros(self.output_init_scale), name="output")(x)


class HyperAdapter(nn.Module):
    """Two hypernetworks generating the kernel ``[in, out]`` and the bias ``[out]`` of one Dense layer.

    Attributes:
      in_features, out_features: shape of the generated layer.
      hidden_dim, num_layers, layer_norm: of both hypernetworks.
      weight_init_scale: orthogonal scale of every layer of the weight hypernetwork (paper: 0.2).
      bias_init: ``"context"`` (ours: hidden layers ``orthogonal(weight_init_scale)``, output layer zero, so generated
        biases start at 0 but can learn to depend on the context) or ``"reference"`` (every layer zero, as the
        reference code: the hidden layers never receive a gradient and the bias is a learned constant,
        known_bugs.md §C item 27).
    """

    in_features: int
    out_features: int
    hidden_dim: int
    num_layers: int = 4
    layer_norm: bool = True
    weight_init_scale: float = 0.2
    bias_init: str = "context"

    def setup(self):
        self.weight_hypernet = HyperNetwork(
            self.hidden_dim,
            self.in_features * self.out_features,
            self.num_layers,
            self.layer_norm,
            hidden_init_scale=self.weight_init_scale,
            output_init_scale=self.weight_init_scale,
        )
        bias_hidden_scale = self.weight_init_scale if self.bias_init == "context" else 0.0
        self.bias_hypernet = HyperNetwork(
            self.hidden_dim,
            self.out_features,
            self.num_layers,
            self.layer_norm,
            hidden_init_scale=bias_hidden_scale,
            output_init_scale=0.0,
        )

    def __call__(self, context: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
        """``context [..., C] -> (kernel [..., in, out], bias [..., out])``; the kernel is the row-major reshape."""
        kernel = self.weight_hypernet(context).reshape(context.shape[:-1] + (self.in_features, self.out_features))
        return kernel, self.bias_hypernet(context)


def generated_dense(inputs: jnp.ndarray, kernel: jnp.ndarray, bias: jnp.ndarray) -> jnp.ndarray:
    """Applies a per-robot generated Dense layer as one batched einsum.

    Args:
      inputs: ``[..., I]``.
      kernel: ``[..., I, O]`` (one kernel per leading index, e.g. per time, env and robot).
      bias: ``[..., O]``.

    Returns:
      ``[..., O]`` with ``out[...] = inputs[...] @ kernel[...] + bias[...]``.
    """
    return jnp.einsum("...i,...io->...o", inputs, kernel) + bias
