"""The study's deep half: DQN and soft DQN (eq. 2.17–2.18), SAC against TD3, on the multi-goal
world of Haarnoja et al. 2017 and on CliffWalking with features.

Importing this package needs no JAX: it registers the gymnasium ids (numpy envs) and nothing
else. The learners (:mod:`rlinf.deep.dqn`, :mod:`rlinf.deep.sac`, :mod:`rlinf.deep.td3`) import
JAX; :func:`rlinf.deep.jaxcheck.require_jax` says in one line how to install it when it is missing.
"""

from rlinf.deep.multigoal_env import register as _register

_register()
