"""TD3 (Fujimoto et al. 2018), the hard actor-critic SAC is measured against: the same twin critics
and the same actor network (acting by tanh(mean), its second head unused), the same budget.

    critic  y = r + γ·min_i Q_i⁻(s', clip(μ⁻(s') + clip(ε, −c, c), −1, 1)),  ε ~ N(0, σ²)
            L_Q = Σ_i mean (Q_i(s, a) − y)²
    actor   L_μ = −mean Q_1(s, μ(s))               (every ``policy_delay`` critic updates)
    targets Q_i⁻, μ⁻ ← (1 − τ)·target + τ·online  (with the actor)

Behaviour is μ(s) plus N(0, exploration_noise²), clipped to the action box; the policy without
exploration is μ itself, deterministic (no entropy to report).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from rlinf.deep import continuous
from rlinf.deep.continuous import Carry, Config
from rlinf.deep.functional import Transition, World


def make(world: World, cfg: Config):
    """Pure ``init``, ``run`` (see :func:`rlinf.deep.continuous.make`) and ``policy(actor, obs)``."""
    n = continuous.nets(world, cfg)

    def policy(actor, obs: jax.Array) -> jax.Array:
        mean, _ = n.actor.apply(actor, obs)
        return jnp.tanh(mean)

    def update(c: Carry, b: Transition, key: jax.Array) -> Carry:
        noise = jnp.clip(cfg.target_noise * jax.random.normal(key, b.action.shape), -cfg.target_noise_clip,
                         cfg.target_noise_clip)  # fmt: skip
        next_action = jnp.clip(policy(c.actor_target, b.next_obs) + noise, -1.0, 1.0)
        next_q = jnp.min(n.q(c.critics_target, b.next_obs, next_action), axis=0)
        y = jax.lax.stop_gradient(b.reward + cfg.gamma * jnp.where(b.terminated, 0.0, next_q))

        def critic_loss(critics):
            return jnp.sum(jnp.mean((n.q(critics, b.obs, b.action) - y) ** 2, axis=1))

        grads = jax.grad(critic_loss)(c.critics)
        steps, critic_opt = n.critic_opt.update(grads, c.critic_opt, c.critics)
        critics = optax.apply_updates(c.critics, steps)
        c = c._replace(critics=critics, critic_opt=critic_opt)

        def actor_step(c: Carry) -> Carry:
            def actor_loss(actor):
                first = jax.tree.map(lambda p: p[0], c.critics)
                return -jnp.mean(n.critic.apply(first, b.obs, policy(actor, b.obs)))

            grads = jax.grad(actor_loss)(c.actor)
            steps, actor_opt = n.actor_opt.update(grads, c.actor_opt, c.actor)
            actor = optax.apply_updates(c.actor, steps)
            return c._replace(
                actor=actor, actor_opt=actor_opt, actor_target=continuous.polyak(cfg.tau, c.actor_target, actor),
                critics_target=continuous.polyak(cfg.tau, c.critics_target, c.critics),
            )  # fmt: skip

        return jax.lax.cond(c.updates % cfg.policy_delay == 0, actor_step, lambda c: c, c)

    def act(c: Carry, obs: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        noise = cfg.exploration_noise * jax.random.normal(key, (obs.shape[0], world.act_dim))
        return jnp.clip(policy(c.actor, obs) + noise, -1.0, 1.0), jnp.full(obs.shape[0], jnp.nan)

    init, run = continuous.make(world, cfg, n, update, act)
    return init, run, policy
