"""The networks, in flax.linen: parameters are plain pytrees, so ``jax.vmap`` over seeds, optax and
``lax.scan`` need no filtering (equinox modules would be partitioned into arrays and statics at
every vmap/scan boundary). The same two-layer torso serves every learner, so SAC and TD3 differ
only in their update rules."""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
"""The actor's log standard deviation is squashed into this range (CleanRL's SAC bounds)."""


class MLP(nn.Module):
    """ReLU layers of the given widths, then a linear layer of ``out`` units."""

    hidden: Sequence[int]
    out: int

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.hidden:
            x = nn.relu(nn.Dense(width)(x))
        return nn.Dense(self.out)(x)


class Critic(nn.Module):
    """Q(s, a) for a continuous action: an MLP on the concatenated observation and action."""

    hidden: Sequence[int]

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        return MLP(self.hidden, 1)(jnp.concatenate([obs, action], axis=-1))[..., 0]


class Actor(nn.Module):
    """A Gaussian's mean and log standard deviation before the tanh squash. SAC samples from it;
    TD3 acts by tanh(mean) and ignores the second head, so both learners own the same network."""

    hidden: Sequence[int]
    act_dim: int

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        out = MLP(self.hidden, 2 * self.act_dim)(obs)
        mean, log_std = out[..., : self.act_dim], out[..., self.act_dim :]
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (jnp.tanh(log_std) + 1.0)
        return mean, log_std


def tanh_gaussian(mean: jax.Array, log_std: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """A reparameterised sample a = tanh(mean + std·ε) and its log density (the change of variables
    subtracts Σ log(1 − a²))."""
    std = jnp.exp(log_std)
    eps = jax.random.normal(key, mean.shape)
    pre = mean + std * eps
    action = jnp.tanh(pre)
    log_normal = -0.5 * eps**2 - log_std - 0.5 * jnp.log(2.0 * jnp.pi)
    log_prob = jnp.sum(log_normal - jnp.log(1.0 - action**2 + 1e-6), axis=-1)
    return action, log_prob
