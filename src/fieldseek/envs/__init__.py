"""Gymnasium and PettingZoo interfaces to fieldseek (the ``envs`` extra).

Importing this package registers ``fieldseek/FieldSeek-v0`` with Gymnasium::

    import gymnasium as gym
    import fieldseek.envs  # noqa: F401

    env = gym.make("fieldseek/FieldSeek-v0", scenario="paper", overrides={"robots.count": 6})
    vec = gym.make_vec("fieldseek/FieldSeek-v0", num_envs=64,
                       vectorization_mode="vector_entry_point")   # the native batched env
    par = fieldseek.envs.parallel_env(scenario="paper")           # PettingZoo, one agent a robot

* :class:`FieldSeekEnv` (:mod:`fieldseek.envs.single`): one episode, the agent in the
  planner's seat;
* :class:`FieldSeekVectorEnv` (:mod:`fieldseek.envs.vector`): B episodes of one scenario in
  one compiled call per step, with Gymnasium's autoreset;
* :func:`parallel_env` (:mod:`fieldseek.envs.multi`): one agent per robot.

Observations and actions are defined once in :mod:`fieldseek.agent.features`, which
:class:`fieldseek.agent.policy.PolicyPlanner` shares to run a trained policy in studies.
"""

from __future__ import annotations

import gymnasium

from fieldseek.envs.multi import FieldSeekParallelEnv, parallel_env
from fieldseek.envs.single import FieldSeekEnv
from fieldseek.envs.vector import FieldSeekVectorEnv

__all__ = ["ENV_ID", "FieldSeekEnv", "FieldSeekParallelEnv", "FieldSeekVectorEnv",
           "parallel_env"]

#: The Gymnasium id of the single-episode environment.
ENV_ID = "fieldseek/FieldSeek-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="fieldseek.envs.single:FieldSeekEnv",
                       vector_entry_point="fieldseek.envs.vector:FieldSeekVectorEnv")
