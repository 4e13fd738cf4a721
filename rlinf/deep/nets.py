"""The networks, in equinox, used as pure functions: ``init(key) -> params`` (a pytree of arrays)
and ``apply(params, x)``, so ``jax.vmap`` over seeds, optax and ``lax.scan`` see only arrays.

Why equinox and not flax: the deep extra stays four small packages (equinox pulls jaxtyping,
typing-extensions, wadler-lindig); flax 0.12 pulls orbax-checkpoint and with it tensorstore,
etils and, through etils' extras, Google Cloud clients and grpc — 60-odd pins in the dev lock for
two dense layers. The same two-layer torso serves every learner, so SAC and TD3 differ only in
their update rules.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
"""The actor's log standard deviation is squashed into this range (CleanRL's SAC bounds)."""


class MLP(eqx.Module):
    """ReLU layers of the given widths, then a linear layer of ``out`` units."""

    layers: list
    in_size: int = eqx.field(static=True)

    def __init__(self, in_size: int, hidden: Sequence[int], out: int, key: jax.Array):
        sizes = [in_size, *hidden, out]
        keys = jax.random.split(key, len(sizes) - 1)
        self.layers = [eqx.nn.Linear(a, b, key=k) for a, b, k in zip(sizes[:-1], sizes[1:], keys)]
        self.in_size = in_size

    def __call__(self, x: jax.Array) -> jax.Array:
        """Over any leading axes of ``x``, as plain matrix products: ``x @ Wᵀ + b`` is one GEMM
        per layer, where vmapping equinox's per-vector ``Linear`` over the batch cost a third
        of SAC's update rate on CPU (python -m bench.deep_sbx)."""
        for layer in self.layers[:-1]:
            x = jax.nn.relu(x @ layer.weight.T + layer.bias)
        last = self.layers[-1]
        return x @ last.weight.T + last.bias


class Critic(eqx.Module):
    """Q(s, a) for a continuous action: an MLP on the concatenated observation and action."""

    mlp: MLP

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int], key: jax.Array):
        self.mlp = MLP(obs_dim + act_dim, hidden, 1, key)

    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        return self.mlp(jnp.concatenate([obs, action], axis=-1))[..., 0]


class Actor(eqx.Module):
    """A Gaussian's mean and log standard deviation before the tanh squash. SAC samples from it;
    TD3 acts by tanh(mean) and ignores the second head, so both learners own the same network."""

    mlp: MLP
    act_dim: int = eqx.field(static=True)

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int], key: jax.Array):
        self.mlp = MLP(obs_dim, hidden, 2 * act_dim, key)
        self.act_dim = act_dim

    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        out = self.mlp(obs)
        mean, log_std = out[..., : self.act_dim], out[..., self.act_dim :]
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (jnp.tanh(log_std) + 1.0)
        return mean, log_std


@dataclass(frozen=True)
class Functional:
    """A module as two pure functions: its arrays are the parameters, the rest is fixed."""

    build: Callable[[jax.Array], eqx.Module]

    def init(self, key: jax.Array) -> Any:
        return eqx.filter(self.build(key), eqx.is_array)

    def apply(self, params: Any, *args: jax.Array) -> Any:
        static = eqx.filter(eqx.filter_eval_shape(self.build, jax.random.key(0)), eqx.is_array, inverse=True)
        return eqx.combine(params, static)(*args)


def tanh_gaussian(mean: jax.Array, log_std: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """A reparameterised sample a = tanh(mean + std·ε) and its log density (the change of variables
    subtracts Σ log(1 − a²))."""
    std = jnp.exp(log_std)
    eps = jax.random.normal(key, mean.shape)
    action = jnp.tanh(mean + std * eps)
    log_normal = -0.5 * eps**2 - log_std - 0.5 * jnp.log(2.0 * jnp.pi)
    log_prob = jnp.sum(log_normal - jnp.log(1.0 - action**2 + 1e-6), axis=-1)
    return action, log_prob
