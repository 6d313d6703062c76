"""CASH's Hyper Adapter: hypernetworks that generate a robot's decoder layer from its context.

The context of robot i is its "full observation" ``concat(o_i, c_i, C_{/i})`` (task observation, own
capabilities, the observed teammates' capabilities), so the generated weights change with the team and with every
observation (paper §"Method"; docs/networks.md).

References:
  Fu et al., "Capability-Aware Shared Hypernetworks for Flexible Heterogeneous Multi-Robot Coordination",
  CoRL 2025, §Method and Appendix (4-layer hypernetworks, LayerNorm before each ReLU, orthogonal init 0.2/0).
  Ha, Dai, Le, "HyperNetworks", ICLR 2017.
"""

from __future__ import annotations

from typing import Callable

import flax.linen as nn
import jax.numpy as jnp


def orthogonal_or_zeros(scale: float):
    """``orthogonal(scale)``; for ``scale == 0`` plain zeros (what ``orthogonal(0)`` gives, without the QR)."""
    if scale == 0.0:
        return nn.initializers.zeros_init()
    return nn.initializers.orthogonal(scale)


class _OutputLayer(nn.Module):
    """A ``Dense(features)`` (same parameter names, shapes and init) that can also apply the layer it generates.

    The hypernetwork's output is the flattened kernel ``[in, out]`` of a generated layer. :meth:`apply_generated`
    computes that layer's output ``x @ K(h)`` straight from the features ``h`` as one 3-operand contraction, without
    materialising a kernel per row: the same numbers up to summation order, and a faster backward pass
    (docs/networks.md, "Performance notes").
    """

    in_features: int
    features: int
    kernel_init: Callable

    def setup(self):
        self.kernel = self.param("kernel", self.kernel_init, (self.in_features, self.features), jnp.float32)
        self.bias = self.param("bias", nn.initializers.zeros_init(), (self.features,), jnp.float32)

    def __call__(self, h: jnp.ndarray) -> jnp.ndarray:
        return h @ self.kernel + self.bias

    def apply_generated(self, h: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
        """``x [..., I] @ reshape(self(h), [..., I, O])`` for ``h [..., J]``, with ``O = features / I``."""
        lead, width = x.shape[:-1], x.shape[-1]
        if self.features % width:
            raise ValueError(f"generated-layer input width {width} does not divide the hypernet output {self.features}")
        kernel = self.kernel.reshape(self.kernel.shape[0], width, self.features // width)
        h2, x2 = h.reshape(-1, h.shape[-1]), x.reshape(-1, width)
        out = jnp.einsum("rj,ri,jio->ro", h2, x2, kernel) + x2 @ self.bias.reshape(width, -1)
        return out.reshape(lead + (out.shape[-1],))


class HyperNetwork(nn.Module):
    """An MLP ``x -> [Dense(hidden) -> LayerNorm? -> ReLU] x (num_layers - 1) -> Dense(out_dim)``.

    All Dense biases start at 0; LayerNorm is flax's default (eps 1e-6, learnable scale and bias), as in the
    reference code's ``HyperNetwork`` (docs/networks.md).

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
    def __call__(self, context: jnp.ndarray, generated_inputs: jnp.ndarray | None = None) -> jnp.ndarray:
        """``context [..., C] -> [..., out_dim]``; with ``generated_inputs x [..., I]`` instead the output of the
        generated layer, ``x @ reshape(output, [I, out_dim / I])`` (see :class:`_OutputLayer`)."""
        x = context
        for layer in range(self.num_layers - 1):
            kernel_init = orthogonal_or_zeros(self.hidden_init_scale)
            x = nn.Dense(self.hidden_dim, kernel_init=kernel_init, name=f"hidden_{layer}")(x)
            if self.layer_norm:
                x = nn.LayerNorm(epsilon=1e-6, name=f"layer_norm_{layer}")(x)
            x = nn.relu(x)
        output = _OutputLayer(x.shape[-1], self.out_dim, orthogonal_or_zeros(self.output_init_scale), name="output")
        return output(x) if generated_inputs is None else output.apply_generated(x, generated_inputs)


class HyperAdapter(nn.Module):
    """Two hypernetworks generating the kernel ``[in, out]`` and the bias ``[out]`` of one Dense layer.

    Attributes:
      in_features, out_features: shape of the generated layer.
      hidden_dim, num_layers, layer_norm: of both hypernetworks.
      weight_init_scale: orthogonal scale of every layer of the weight hypernetwork (paper: 0.2).
      bias_init: ``"context"`` (ours: hidden layers ``orthogonal(weight_init_scale)``, output layer zero, so generated
        biases start at 0 but can learn to depend on the context) or ``"reference"`` (every layer zero, as the
        reference code: the hidden layers never receive a gradient and the bias is a learned constant,
        ref. §C item 27).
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

    def apply_generated(self, context: jnp.ndarray, inputs: jnp.ndarray) -> jnp.ndarray:
        """The generated layer applied to ``inputs [..., in]``: ``generated_dense(inputs, *self(context))``, computed
        without materialising the per-row kernels (fewer, larger ops; see :class:`_OutputLayer`)."""
        if inputs.shape[-1] != self.in_features:
            raise ValueError(f"generated layer input has width {inputs.shape[-1]}; expected {self.in_features}")
        return self.weight_hypernet(context, inputs) + self.bias_hypernet(context)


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
