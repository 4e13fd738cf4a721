"""Soft actor-critic (Haarnoja et al. 2018): twin critics, a tanh-Gaussian actor, the entropy
weight α = 1/β fixed (β the reward scale, as in the tabular soft code) or tuned to a target entropy.

    critic  y = r + γ·(min_i Q_i⁻(s', a') − α·log π(a'|s')),  a' ~ π(·|s')     (V = 0 if terminated)
            L_Q = Σ_i mean (Q_i(s, a) − y)²
    actor   L_π = mean (α·log π(a|s) − min_i Q_i(s, a)),  a ~ π(·|s) reparameterised
    alpha   L_α = −mean log α·(log π(a|s) + target_entropy)        (only when tuned)
    targets Q_i⁻ ← (1 − τ)·Q_i⁻ + τ·Q_i

Q is in reward units; the policy maximises E[Σ γᵗ (r + α·H)], i.e. the study's soft objective
of β·r with β = 1/α. Behaviour samples the policy itself.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from rlinf.deep import continuous
from rlinf.deep.continuous import Carry, Config
from rlinf.deep.functional import Transition, World
from rlinf.deep.nets import tanh_gaussian


def make(world: World, cfg: Config):
    """Pure ``init``, ``run`` (see :func:`rlinf.deep.continuous.make`) and ``policy(actor, obs, key)``."""
    n, update, act, policy = rule(world, cfg)
    init, run = continuous.make(world, cfg, n, update, act)
    return init, run, policy


def rule(world: World, cfg: Config):
    """SAC's networks, ``update(carry, batch, key)`` (one gradient step), ``act`` and ``policy``:
    what :func:`make` wraps in the env loop, and what a benchmark times on its own."""
    n = continuous.nets(world, cfg)
    target_entropy = -float(world.act_dim) if cfg.target_entropy is None else cfg.target_entropy

    def policy(actor, obs: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        mean, log_std = n.actor.apply(actor, obs)
        return tanh_gaussian(mean, log_std, key)

    def update(c: Carry, b: Transition, key: jax.Array) -> Carry:
        k_next, k_now = jax.random.split(key)
        alpha = jnp.exp(c.log_alpha)

        next_action, next_log_prob = policy(c.actor, b.next_obs, k_next)
        next_q = jnp.min(n.q(c.critics_target, b.next_obs, next_action), axis=0) - alpha * next_log_prob
        y = jax.lax.stop_gradient(b.reward + cfg.gamma * jnp.where(b.terminated, 0.0, next_q))

        def critic_loss(critics):
            return jnp.sum(jnp.mean((n.q(critics, b.obs, b.action) - y) ** 2, axis=1))

        grads = jax.grad(critic_loss)(c.critics)
        steps, critic_opt = n.critic_opt.update(grads, c.critic_opt, c.critics)
        critics = optax.apply_updates(c.critics, steps)

        def actor_loss(actor):
            action, log_prob = policy(actor, b.obs, k_now)
            return jnp.mean(alpha * log_prob - jnp.min(n.q(critics, b.obs, action), axis=0)), log_prob

        grads, log_prob = jax.grad(actor_loss, has_aux=True)(c.actor)
        steps, actor_opt = n.actor_opt.update(grads, c.actor_opt, c.actor)
        actor = optax.apply_updates(c.actor, steps)

        log_alpha, alpha_opt = c.log_alpha, c.alpha_opt
        if cfg.autotune:
            gap = jax.lax.stop_gradient(jnp.mean(log_prob) + target_entropy)
            steps, alpha_opt = n.alpha_opt.update(-gap, c.alpha_opt, c.log_alpha)  # ∂L_α/∂log α = −gap
            log_alpha = optax.apply_updates(c.log_alpha, steps)

        return c._replace(
            actor=actor, critics=critics, critics_target=continuous.polyak(cfg.tau, c.critics_target, critics),
            log_alpha=log_alpha, actor_opt=actor_opt, critic_opt=critic_opt, alpha_opt=alpha_opt,
        )  # fmt: skip

    def act(c: Carry, obs: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        action, log_prob = policy(c.actor, obs, key)
        return action, -log_prob

    return n, update, act, policy
