"""PettingZoo: one agent per robot, each choosing its own velocity.

:func:`parallel_env` builds a :class:`FieldSeekParallelEnv` (PettingZoo's ``ParallelEnv``).
Agent ``"robot_i"`` commands robot ``i``'s velocity as a fraction of the robot speed limit
``robots.max_speed_ratio × robots.speed`` (``Box(-1, 1, (2,))``); without
``formation=True`` no formation controller acts (with it, the controller's slot correction
is added to each robot's own velocity). The team still shares one cooperative filter and one
reconstruction, as in the runner (:meth:`~fieldseek.experiment.session.EpisodeSession.
step_robots`).

Observation of robot ``i`` (float32, bounded, shape ``(4 + 5 (N − 1),)``):
``[z_i / s, valid_i, x_i / L_x, y_i / L_y]`` — its own reading over the value scale ``s``
(clipped to ±clip; 0 when missing), 1 when the reading is there, and its position over the
domain's extent — then, for every other robot ``j`` in index order (its neighbours: the
team's communication graph is complete, as the cooperative filter assumes),
``[z_j / s, valid_j, (x_j − x_i) / L_x, (y_j − y_i) / L_y, alive_j]``.

Every agent gets the team's reward, the drop of the normalised mapping error over the step
(plus ``source_bonus`` per true source found). All agents terminate when Ω is visited or the
source limit is reached and are truncated at the step budget. The robot lost at
``robots.failure_step`` is terminated at that step and leaves ``agents`` after it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from fieldseek.agent.features import AgentSpec, SourceTracker
from fieldseek.envs._common import (
    FrameDrawer,
    check_render_mode,
    env_mapper,
    make_scenario,
    real_action,
    reward_bonus,
    session_frame,
)
from fieldseek.envs.single import step_reward
from fieldseek.experiment import step_kernels as sk
from fieldseek.experiment.session import EpisodeSession
from fieldseek.scenario import Scenario
from fieldseek.scenario.schema import checked_run_value

__all__ = ["FieldSeekParallelEnv", "parallel_env"]


class FieldSeekParallelEnv(ParallelEnv):
    """One episode with one agent per robot (see the module docstring).

    Parameters
    ----------
    scenario : str or Scenario, optional
        A built-in name, a TOML path or a scenario (default ``"paper"``).
    overrides : mapping, optional
        Dotted scenario keys to override.
    steps : int, optional
        Step budget (default: ``run.steps``).
    formation : bool, optional
        Add the formation controller's correction to each robot's velocity (default False).
    source_bonus : float, optional
        Reward per true source found (default 0).
    value_scale : float, optional
        Concentration scale (default: the initial field's peak).
    method : str or None, optional
        Reconstruction method (default None: the scenario's ``estimation.method``, the map
        ``fieldseek run`` draws and scores). ``"paper"`` is the cheap one (~40 µs a step,
        compiled in the batched env); choosing a mapper other than the scenario's warns
        (:class:`~fieldseek.envs._common.MapperChoiceWarning`). The one in use is
        ``env.mapper_name`` and ``info["mapper"]``.
    render_mode : {"rgb_array"}, optional
        ``render()`` returns truth | map with the robots.
    """

    metadata = {"name": "fieldseek_v0", "render_modes": ["rgb_array"], "render_fps": 8,
                "is_parallelizable": True}

    def __init__(self, scenario: str | Scenario = "paper", *,
                 overrides: Mapping[str, Any] | None = None, steps: int | None = None,
                 formation: bool = False, source_bonus: float = 0.0,
                 value_scale: float | None = None, method: str | None = None,
                 render_mode: str | None = None) -> None:
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.scenario = make_scenario(scenario, overrides, steps)
        self.mapper_name = env_mapper(self.scenario, method, type(self).__name__)
        self.scenario = self.scenario.with_overrides({"estimation.method": self.mapper_name})
        sc = self.scenario
        self.formation = bool(formation)
        self.source_bonus = reward_bonus(source_bonus)
        self._agent = AgentSpec.from_scenario(sc, value_scale=value_scale)
        n = sc.robots.count
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.max_speed = sc.robots.speed * sc.robots.max_speed_ratio
        c = self._agent.clip
        own_lo, own_hi = [-c, 0.0, 0.0, 0.0], [c, 1.0, 1.0, 1.0]
        nb_lo, nb_hi = [-c, 0.0, -1.0, -1.0, 0.0], [c, 1.0, 1.0, 1.0, 1.0]
        low = np.array(own_lo + nb_lo * (n - 1), dtype=np.float32)
        high = np.array(own_hi + nb_hi * (n - 1), dtype=np.float32)
        self._obs_space = spaces.Box(low, high, dtype=np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self.session = EpisodeSession(sc)
        self.sources = SourceTracker(sc)
        limit = sc.planner.source_limit
        self.source_limit = limit if limit > 0 else None
        self._error = math.nan
        self._velocities = np.zeros((n, 2))
        self._rng = np.random.default_rng()
        self._drawer: FrameDrawer | None = None

    def __repr__(self) -> str:
        """The scenario and, loudly, the mapper the reward is measured on."""
        return (f"<FieldSeekParallelEnv scenario={self.scenario.name!r} "
                f"mapper={self.mapper_name!r} robots={len(self.possible_agents)}>")

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of every agent (see the module docstring)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        """``Box(-1, 1, (2,))``: the robot's velocity as a fraction of its speed limit."""
        return self._act_space

    def _observations(self) -> dict[str, np.ndarray]:
        loop = self.session.loop
        spec = self._agent
        lx, ly = self.scenario.grid.extent
        s, c = spec.value_scale, spec.clip
        valid = np.isfinite(loop.readings) & loop.active
        z = np.where(valid, np.clip(np.nan_to_num(loop.readings) / s, -c, c), 0.0)
        pos = loop.positions
        alive = loop.active.astype(np.float64)
        out = {}
        n = pos.shape[0]
        for agent in self.agents:
            i = self._index[agent]
            own = [z[i], float(valid[i]), pos[i, 0] / lx, pos[i, 1] / ly]
            others = [j for j in range(n) if j != i]
            nb = np.column_stack([z[others], valid[others], (pos[others, 0] - pos[i, 0]) / lx,
                                  (pos[others, 1] - pos[i, 1]) / ly, alive[others]])
            obs = np.concatenate([own, nb.ravel()]).astype(np.float32)
            out[agent] = np.clip(obs, self._obs_space.low, self._obs_space.high)
        return out

    def _info(self) -> dict[str, Any]:
        row = self.session.row
        return {"mapping_error": float(row[sk.MAPPING_ERROR]),
                "normalized_error": float(row[sk.NORMALIZED_ERROR]),
                "coverage": float(row[sk.COVERAGE]), "sources_found": self.sources.count,
                "step": self.session.k, "mapper": self.mapper_name}

    def reset(self, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray],
                                                              dict[str, dict[str, Any]]]:
        """Start an episode.

        Parameters
        ----------
        seed : int, optional
            The episode's seed (as ``run_episode``); without it one is drawn from the
            environment's generator (seeded by the last seed given).
        options : dict, optional
            Not used.

        Returns
        -------
        observations : dict
            Per agent.
        infos : dict
            Per agent: ``mapping_error``, ``normalized_error``, ``coverage``,
            ``sources_found``, ``step``.
        """
        if seed is not None:
            episode_seed = checked_run_value("seed", seed)  # an integer 0 <= seed < 2**63
            self._rng = np.random.default_rng(episode_seed)
        else:
            episode_seed = int(self._rng.integers(2**63 - 1))
        obs = self.session.reset(episode_seed)
        self.agents = [a for a in self.possible_agents
                       if self.session.loop.active[self._index[a]]]
        self.sources.reset()
        self.sources.visit(obs.centre, 0)
        self._error = float(self.session.row[sk.NORMALIZED_ERROR])
        info = self._info()
        return self._observations(), {a: dict(info) for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[
            dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict[str, Any]]]:
        """Move every robot by its agent's action (a missing action: stay).

        Parameters
        ----------
        actions : dict
            Agent name → ``ndarray`` of shape (2,), fractions of the robot speed limit.

        Returns
        -------
        observations, rewards, terminations, truncations, infos : dict
            Per agent of this step (the agents before the step).
        """
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions: expected a dict of agent name -> action, got "
                            f"{type(actions).__name__} (e.g. {{'robot_0': [0.5, 0.0]}})")
        u = self._velocities
        u[:] = 0.0
        for agent, a in actions.items():
            if agent not in self._index:
                raise ValueError(f"unknown agent {agent!r}")
            v = real_action(a, f"action of {agent}")
            if not np.isfinite(v).all():
                raise ValueError(f"non-finite action of {agent}")
            norm = math.hypot(v[0], v[1])
            u[self._index[agent]] = (v / norm if norm > 1.0 else v) * self.max_speed
        obs = self.session.step_robots(u, formation=self.formation)
        s = self.session
        row = s.row
        new = self.sources.visit(obs.centre, s.k)
        error = float(row[sk.NORMALIZED_ERROR])
        reward = step_reward(self._error, error, new, self.source_bonus)
        self._error = error
        visited = s.loop.visited
        team_done = self._agent.omega_visited(visited.kernel_buffers()[0], visited.count) or (
            self.source_limit is not None and self.sources.count >= self.source_limit)
        truncated = s.at_budget
        before = self.agents
        observations = self._observations()
        info = self._info()
        terminations = {a: bool(team_done or not s.loop.active[self._index[a]])
                        for a in before}
        truncations = {a: bool(truncated) for a in before}
        rewards = {a: reward for a in before}
        infos = {a: dict(info) for a in before}
        self.agents = [a for a in before if not (terminations[a] or truncations[a])]
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """An RGB frame of truth | map with the robots (with ``render_mode="rgb_array"``).

        Returns
        -------
        ndarray of uint8, shape (H, W, 3), or None
            The frame.
        """
        if self.render_mode != "rgb_array":
            return None
        self._drawer, frame = session_frame(self._drawer, self.session, self.scenario,
                                            with_error=False)
        return frame

    def close(self) -> None:
        """Release the render figure."""
        if self._drawer is not None:
            self._drawer.close()
            self._drawer = None


def parallel_env(**kwargs: Any) -> FieldSeekParallelEnv:
    """The PettingZoo parallel environment (keywords as :class:`FieldSeekParallelEnv`).

    Parameters
    ----------
    **kwargs
        ``scenario``, ``overrides``, ``steps``, ``formation``, ``source_bonus``,
        ``value_scale``, ``method``, ``render_mode``.

    Returns
    -------
    FieldSeekParallelEnv
        The environment.
    """
    return FieldSeekParallelEnv(**kwargs)
