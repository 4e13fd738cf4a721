"""DQN (the study's eq. 2.17–2.18) and soft DQN, one page, CleanRL-style, every step jitted.

    hard   Q_target = r + γ·max_a' Q_θ⁻(s', a')
    soft   Q_target = r + γ·V_θ⁻(s'),   V(s') = (1/β)·log Σ_a' exp(β·Q_θ⁻(s', a'))
    both   θ ← θ − ε·∇_θ ‖Q_target − Q_θ(s, a)‖²        (V = 0 after a terminating step)

θ⁻ is the target network, copied from θ every ``target_period`` updates; (s, a, r, s') come from
a replay buffer. Q is in reward units, so soft Q·β is the tabular code's β-scaled Q (rlinf.solve's
soft solution) and β → ∞ gives back DQN; the soft policy is softmax(β·Q). Behaviour is ε-uniform,
otherwise greedy (hard) or softmax(β·Q) (soft), as in the tabular kernels.

The env runs inside the jitted scan (PureJaxRL): :func:`make` gives pure ``init(key)`` and
``run(carry)`` functions that :mod:`rlinf.deep.driver` vmaps over seeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import optax

from rlinf.deep import replay
from rlinf.deep.functional import Log, Transition, World, learn_when, step_autoreset
from rlinf.deep.nets import MLP, Functional


@dataclass(frozen=True)
class Config:
    steps: int = 20_000
    """Env steps per seed (over all of its envs)."""
    num_envs: int = 4
    """Parallel envs per seed; one update per vector step (``train_every`` of them)."""
    beta: float | None = None
    """Inverse temperature / reward scale of soft DQN; None is hard DQN."""
    gamma: float = 0.99
    """Discount."""
    lr: float = 1e-3
    """Adam step size ε of eq. 2.18."""
    buffer_size: int = 50_000
    """Replay capacity (rows)."""
    batch_size: int = 128
    """Replay rows per update."""
    learning_starts: int = 1_000
    """Env steps of pure behaviour before the first update."""
    train_every: int = 1
    """Vector steps between updates."""
    target_period: int = 250
    """Updates between copies of θ into the target network θ⁻."""
    eps_start: float = 1.0
    """ε at the first step."""
    eps_end: float = 0.05
    """ε after the decay."""
    eps_fraction: float = 0.5
    """Share of the steps over which ε decays linearly."""
    hidden: tuple[int, ...] = (64, 64)
    """Widths of the Q-network's ReLU layers."""

    @property
    def iterations(self) -> int:
        return max(1, self.steps // self.num_envs)


class Carry(NamedTuple):
    params: Any
    target: Any
    opt_state: Any
    buffer: replay.Buffer
    env_state: Any
    obs: jax.Array
    key: jax.Array
    iteration: jax.Array
    updates: jax.Array


def state_value(cfg: Config, q: jax.Array) -> jax.Array:
    """V(s) from Q(s, ·): max (hard) or (1/β)·log Σ exp(β·Q) (soft)."""
    if cfg.beta is None:
        return jnp.max(q, axis=-1)
    return jax.nn.logsumexp(cfg.beta * q, axis=-1) / cfg.beta


def policy_logits(cfg: Config, q: jax.Array) -> jax.Array:
    """The policy without exploration as logits: softmax(β·Q) (soft), or the arg max (hard)."""
    if cfg.beta is None:
        return jnp.where(q == jnp.max(q, axis=-1, keepdims=True), 0.0, -jnp.inf)
    return cfg.beta * q


def make(world: World, cfg: Config):
    """Pure ``init(key) -> Carry``, ``run(carry, n) -> (Carry, Log[n, envs])`` and ``q(params, obs)``."""
    net = Functional(lambda key: MLP(world.obs_dim, cfg.hidden, world.n_actions, key))
    optimiser = optax.adam(cfg.lr)

    def epsilon(iteration: jax.Array) -> jax.Array:
        decay = max(1.0, cfg.eps_fraction * cfg.iterations)
        return jnp.maximum(cfg.eps_end, cfg.eps_start + (cfg.eps_end - cfg.eps_start) * iteration / decay)

    def loss(params, target, batch: Transition) -> jax.Array:
        q = net.apply(params, batch.obs)
        q_taken = jnp.take_along_axis(q, batch.action[:, None], axis=1)[:, 0]
        v_next = state_value(cfg, net.apply(target, batch.next_obs))
        q_target = batch.reward + cfg.gamma * jnp.where(batch.terminated, 0.0, v_next)  # eq. 2.17
        return jnp.mean((jax.lax.stop_gradient(q_target) - q_taken) ** 2)  # eq. 2.18

    def update(carry: Carry, key: jax.Array) -> Carry:
        batch = replay.sample(carry.buffer, key, cfg.batch_size)
        grads = jax.grad(loss)(carry.params, carry.target, batch)
        steps, opt_state = optimiser.update(grads, carry.opt_state, carry.params)
        params = optax.apply_updates(carry.params, steps)
        updates = carry.updates + 1
        target = jax.tree.map(lambda t, p: jnp.where(updates % cfg.target_period == 0, p, t), carry.target, params)
        return carry._replace(params=params, target=target, opt_state=opt_state, updates=updates)

    def act(params, obs: jax.Array, eps: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        logits = policy_logits(cfg, net.apply(params, obs))
        k_explore, k_uniform, k_policy = jax.random.split(key, 3)
        chosen = jax.random.categorical(k_policy, logits)
        uniform = jax.random.randint(k_uniform, chosen.shape, 0, world.n_actions)
        action = jnp.where(jax.random.uniform(k_explore, chosen.shape) < eps, uniform, chosen)
        return action.astype(jnp.int32), policy_entropy(logits)

    def step(carry: Carry, _) -> tuple[Carry, Log]:
        key, k_act, k_reset, k_update = jax.random.split(carry.key, 4)
        eps = epsilon(carry.iteration)
        action, entropy = act(carry.params, carry.obs, eps, k_act)
        resets = jax.random.split(k_reset, cfg.num_envs)
        env_state, obs, tr = jax.vmap(lambda s, o, a, k: step_autoreset(world, s, o, a, k))(
            carry.env_state, carry.obs, action, resets
        )
        carry = carry._replace(buffer=replay.add(carry.buffer, tr), env_state=env_state, obs=obs, key=key)
        ready = (carry.buffer.count >= cfg.learning_starts) & (carry.iteration % cfg.train_every == 0)
        carry = learn_when(ready, update, carry, k_update)
        log = Log(tr.reward, tr.done, tr.terminated, tr.goal, jnp.full(cfg.num_envs, eps), entropy)
        return carry._replace(iteration=carry.iteration + 1), log

    def init(key: jax.Array) -> Carry:
        k_net, k_env, key = jax.random.split(key, 3)
        env_state, obs = jax.vmap(world.reset)(jax.random.split(k_env, cfg.num_envs))
        params = net.init(k_net)
        no = jnp.bool_(False)
        example = Transition(obs[0], jnp.int32(0), jnp.float32(0), obs[0], no, no, jnp.int32(0))
        buffer = replay.empty(example, cfg.buffer_size)
        return Carry(params, params, optimiser.init(params), buffer, env_state, obs, key, jnp.int32(0), jnp.int32(0))

    def run(carry: Carry, n: int) -> tuple[Carry, Log]:
        return jax.lax.scan(step, carry, None, length=n)

    return init, run, net.apply


def policy_entropy(logits: jax.Array) -> jax.Array:
    """Entropy (nats) of softmax(logits) along the last axis; −inf logits carry no mass."""
    p = jax.nn.softmax(logits, axis=-1)
    return -jnp.sum(jnp.where(p > 0, p * jnp.log(jnp.where(p > 0, p, 1.0)), 0.0), axis=-1)
