"""What SAC and TD3 share, so their files hold only their update rules: the config, the carry, the
twin critics, the step through the vectorised envs and the replay, and the per-step log."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from rlinf.deep import replay
from rlinf.deep.functional import Log, Transition, World, learn_when, step_autoreset
from rlinf.deep.nets import Actor, Critic, Functional


@dataclass(frozen=True)
class Config:
    steps: int = 16_000
    """Env steps per seed (over all of its envs)."""
    num_envs: int = 8
    """Parallel envs per seed; ``updates_per_step`` updates per vector step."""
    updates_per_step: int = 1
    """Gradient updates per vector step (one vector step is ``num_envs`` env steps)."""
    gamma: float = 0.99
    """Discount."""
    tau: float = 0.005
    """Polyak rate of the target critics (and TD3's target actor)."""
    lr: float = 1e-3
    """Adam step size of actor and critics."""
    batch_size: int = 128
    """Replay rows per update."""
    buffer_size: int = 50_000
    """Replay capacity (rows)."""
    learning_starts: int = 2_000
    """Env steps of uniform random actions before the first update."""
    hidden: tuple[int, ...] = (64, 64)
    """Widths of actor and critic ReLU layers (the same for SAC and TD3)."""
    beta: float = 1.0
    """SAC: reward scale / inverse temperature; the entropy weight is α = 1/β (ignored when tuned)."""
    autotune: bool = False
    """SAC: tune α to keep the policy's entropy at ``target_entropy``."""
    target_entropy: float | None = None
    """SAC: the tuned entropy (nats); None is −(action dimensions), SAC's default."""
    policy_delay: int = 2
    """TD3: critic updates per actor update."""
    exploration_noise: float = 0.1
    """TD3: std of the Gaussian added to tanh(mean) when acting."""
    target_noise: float = 0.2
    """TD3: std of the target policy smoothing noise."""
    target_noise_clip: float = 0.5
    """TD3: bound of the smoothing noise."""

    @property
    def iterations(self) -> int:
        return max(1, self.steps // self.num_envs)


class Carry(NamedTuple):
    actor: Any
    actor_target: Any
    critics: Any
    """Two critics' parameters stacked on a leading axis of 2."""
    critics_target: Any
    log_alpha: jax.Array
    actor_opt: Any
    critic_opt: Any
    alpha_opt: Any
    buffer: replay.Buffer
    env_state: Any
    obs: jax.Array
    key: jax.Array
    iteration: jax.Array
    updates: jax.Array


@dataclass(frozen=True)
class Nets:
    actor: Functional
    critic: Functional
    actor_opt: optax.GradientTransformation
    critic_opt: optax.GradientTransformation
    alpha_opt: optax.GradientTransformation

    def q(self, critics: Any, obs: jax.Array, action: jax.Array) -> jax.Array:
        """float[2, ...]: both critics' Q(s, a)."""
        return jax.vmap(lambda p: self.critic.apply(p, obs, action))(critics)


def nets(world: World, cfg: Config) -> Nets:
    adam = optax.adam(cfg.lr)
    return Nets(
        Functional(lambda k: Actor(world.obs_dim, world.act_dim, cfg.hidden, k)),
        Functional(lambda k: Critic(world.obs_dim, world.act_dim, cfg.hidden, k)),
        adam,
        adam,
        adam,
    )


def polyak(tau: float, target: Any, online: Any) -> Any:
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


Update = Callable[[Carry, Transition, jax.Array], Carry]
Act = Callable[[Carry, jax.Array, jax.Array], tuple[jax.Array, jax.Array]]
"""``act(carry, obs[envs], key) -> (action[envs, act_dim], entropy[envs])``."""


def make(world: World, cfg: Config, n: Nets, update: Update, act: Act):
    """Pure ``init(key) -> Carry`` and ``run(carry, n) -> (Carry, Log[n, envs])`` around the
    learner's ``update`` (one gradient step on a replay batch) and ``act`` (its behaviour)."""

    def step(carry: Carry, _) -> tuple[Carry, Log]:
        key, k_act, k_random, k_reset, k_update = jax.random.split(carry.key, 5)
        action, entropy = act(carry, carry.obs, k_act)
        warm = carry.buffer.count < cfg.learning_starts
        uniform = jax.random.uniform(k_random, action.shape, minval=-1.0, maxval=1.0)
        action = jnp.where(warm, uniform, action)
        entropy = jnp.where(warm, jnp.nan, entropy)
        resets = jax.random.split(k_reset, cfg.num_envs)
        env_state, obs, tr = jax.vmap(lambda s, o, a, k: step_autoreset(world, s, o, a, k))(
            carry.env_state, carry.obs, action, resets
        )
        carry = carry._replace(buffer=replay.add(carry.buffer, tr), env_state=env_state, obs=obs, key=key)

        def learn(c: Carry, k: jax.Array) -> Carry:
            for k_one in jax.random.split(k, cfg.updates_per_step):
                k_sample, k_rule = jax.random.split(k_one)
                c = update(c, replay.sample(c.buffer, k_sample, cfg.batch_size), k_rule)
                c = c._replace(updates=c.updates + 1)
            return c

        carry = learn_when(carry.buffer.count >= cfg.learning_starts, learn, carry, k_update)
        log = Log(tr.reward, tr.done, tr.terminated, tr.goal, jnp.full(cfg.num_envs, jnp.nan), entropy)
        return carry._replace(iteration=carry.iteration + 1), log

    def init(key: jax.Array) -> Carry:
        k_actor, k_critic, k_env, key = jax.random.split(key, 4)
        env_state, obs = jax.vmap(world.reset)(jax.random.split(k_env, cfg.num_envs))
        actor = n.actor.init(k_actor)
        critics = jax.vmap(n.critic.init)(jax.random.split(k_critic, 2))
        log_alpha = jnp.log(jnp.float32(1.0 / cfg.beta))
        zero_a = jnp.zeros(world.act_dim, jnp.float32)
        no = jnp.bool_(False)
        example = Transition(obs[0], zero_a, jnp.float32(0), obs[0], no, no, jnp.int32(0))
        return Carry(
            actor, actor, critics, critics, log_alpha,
            n.actor_opt.init(actor), n.critic_opt.init(critics), n.alpha_opt.init(log_alpha),
            replay.empty(example, cfg.buffer_size), env_state, obs, key, jnp.int32(0), jnp.int32(0),
        )  # fmt: skip

    def run(carry: Carry, n: int) -> tuple[Carry, Log]:
        return jax.lax.scan(step, carry, None, length=n)

    return init, run
