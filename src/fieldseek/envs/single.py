"""``fieldseek/FieldSeek-v0``: one episode of a scenario with the agent in the planner's seat.

Each ``step`` is one step of the runner's loop (:class:`~fieldseek.experiment.session.
EpisodeSession`): the action becomes the formation centre's velocity, the team moves, the
truth and the map take their PDE step and the robots sense again.

* **Action**: ``Box(-1, 1, (2,))``, the centre velocity as a fraction of v_c, or with
  ``action="discrete"`` ``Discrete(9)``: stay, E, NE, N, NW, W, SW, S, SE
  (:mod:`fieldseek.agent.features`). Either is limited so that one step keeps the
  centre in Ω shrunk by the formation radius, as planners' commands are.
* **Observation**: a ``Dict`` of ``"filter"`` (6,), ``"position"`` (2,), ``"map"`` (c, c)
  and ``"visited"`` (c, c), or with ``observation="flat"`` one ``Box`` of ``8 + 2 c²``;
  float32 and bounded; see :mod:`fieldseek.agent.features` for every entry.
* **Reward**: the drop of the normalised mapping error ``e_M / Σ|z|`` over the step, plus
  ``source_bonus`` for each true source found for the first time (the centre within one
  view-scope width of it, the radius the runner's metrics match declarations with). Over an
  episode the rewards sum to the first step's normalised error minus the last one's (plus
  the bonuses).
* **terminated** when no unvisited node is left in Ω shrunk by the formation radius (where
  the planners end), or when ``planner.source_limit`` > 0 sources have been found;
  **truncated** at the step budget ``run.steps``.
* ``info``: ``mapping_error`` (e_M of (11)), ``normalized_error``, ``coverage``,
  ``sources_found`` (true sources found so far), ``step``, ``mapper`` (the reconstruction
  method the reward is measured on: by default the scenario's ``estimation.method``, as in
  ``fieldseek run``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from fieldseek.agent.features import ActionKind, AgentSpec, Layout, SourceTracker
from fieldseek.envs._common import (
    FrameDrawer,
    action_space,
    check_render_mode,
    env_mapper,
    make_scenario,
    observation_space,
    reward_bonus,
    session_frame,
)
from fieldseek.experiment import step_kernels as sk
from fieldseek.experiment.session import EpisodeSession
from fieldseek.planning.base import Observation
from fieldseek.scenario import Scenario
from fieldseek.scenario.schema import checked_run_value

__all__ = ["FieldSeekEnv", "step_reward"]


def step_reward(before: float, after: float, new_sources: int, bonus: float) -> float:
    """The reward of one step: the normalised error's drop plus the source bonus.

    Parameters
    ----------
    before, after : float
        Normalised mapping error at the start and at the end of the step (NaN when the true
        field is zero; the drop then counts as 0).
    new_sources : int
        True sources found for the first time at the end of the step.
    bonus : float
        Reward per new source.

    Returns
    -------
    float
        The reward.
    """
    drop = before - after
    return (drop if math.isfinite(drop) else 0.0) + bonus * new_sources


class FieldSeekEnv(gym.Env[Any, Any]):
    """One run of a scenario as a Gymnasium environment (see the module docstring).

    Parameters
    ----------
    scenario : str or Scenario, optional
        A built-in name, a TOML path or a scenario (default ``"paper"``).
    overrides : mapping, optional
        Dotted scenario keys to override, e.g. ``{"robots.count": 6}``.
    steps : int, optional
        Step budget (default: the scenario's ``run.steps``).
    crop : int, optional
        Side of the egocentric crops of the map and the visited map, nodes (odd; default 15).
    action : {"continuous", "discrete"}, optional
        Action kind.
    observation : {"dict", "flat"}, optional
        Observation layout.
    source_bonus : float, optional
        Reward per true source found (default 0).
    value_scale : float, optional
        Concentration scale of the observation (default: the initial field's peak).
    method : str or None, optional
        Reconstruction method (default None: the scenario's ``estimation.method``, the map
        ``fieldseek run`` draws and scores). ``"paper"`` is the cheap one (~40 µs a step,
        compiled in the batched env); choosing a mapper other than the scenario's warns
        (:class:`~fieldseek.envs._common.MapperChoiceWarning`). The one in use is
        ``env.mapper_name`` and ``info["mapper"]``.
    render_mode : {"rgb_array"}, optional
        ``render()`` returns an RGB frame of truth | map with the robots.
    record_every : int, optional
        Snapshot interval of ``env.session.result()`` (default: only the first and the last
        step; snapshots cost a copy of three grids each).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(self, scenario: str | Scenario = "paper", *,
                 overrides: Mapping[str, Any] | None = None, steps: int | None = None,
                 crop: int = 15, action: ActionKind = "continuous",
                 observation: Layout = "dict", source_bonus: float = 0.0,
                 value_scale: float | None = None, method: str | None = None,
                 render_mode: str | None = None, record_every: int | None = None) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.scenario = make_scenario(scenario, overrides, steps)
        self.mapper_name = env_mapper(self.scenario, method, type(self).__name__)
        self.scenario = self.scenario.with_overrides({"estimation.method": self.mapper_name})
        self._agent = AgentSpec.from_scenario(self.scenario, crop=crop, value_scale=value_scale,
                                             layout=observation, action=action)
        self.source_bonus = reward_bonus(source_bonus)
        self.render_mode = render_mode
        self.observation_space = observation_space(self._agent)
        self.action_space = action_space(self._agent)
        every = self.scenario.run.steps if record_every is None else int(record_every)
        recorded = self.scenario.with_overrides({"run.record_every": every})
        self.session = EpisodeSession(recorded)
        self.sources = SourceTracker(self.scenario)
        limit = self.scenario.planner.source_limit
        self.source_limit = limit if limit > 0 else None
        self._error = math.nan
        self._needs_reset = True
        self._drawer: FrameDrawer | None = None

    def __repr__(self) -> str:
        """The scenario and, loudly, the mapper the reward is measured on."""
        return (f"<FieldSeekEnv scenario={self.scenario.name!r} mapper={self.mapper_name!r} "
                f"steps={self.scenario.run.steps}>")

    @property
    def agent_spec(self) -> AgentSpec:
        """The observation and action convention (hand it to a ``PolicyPlanner``)."""
        return self._agent

    def _outcome(self, obs: Observation) -> tuple[Any, float, bool, dict[str, Any]]:
        """Observation, reward, terminated and info of the step just sensed."""
        s = self.session
        row = s.row
        new = self.sources.visit(obs.centre, s.k)
        error = float(row[sk.NORMALIZED_ERROR])
        reward = step_reward(self._error, error, new, self.source_bonus)
        self._error = error
        visited = s.loop.visited
        found = self.sources.count
        terminated = self._agent.omega_visited(visited.kernel_buffers()[0], visited.count) or (
            self.source_limit is not None and found >= self.source_limit)
        info = {"mapping_error": float(row[sk.MAPPING_ERROR]), "normalized_error": error,
                "coverage": float(row[sk.COVERAGE]), "sources_found": found, "step": s.k,
                "mapper": self.mapper_name}
        return self._agent.observe(obs), reward, terminated, info

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start an episode.

        Parameters
        ----------
        seed : int, optional
            Seeds the environment's generator; the episode then runs with exactly this seed
            (as ``run_episode(..., seed=seed)``). Without it the episode's seed is drawn
            from the generator.
        options : dict, optional
            Not used.

        Returns
        -------
        observation : dict or ndarray
            The observation at step 0.
        info : dict
            See the module docstring.
        """
        if seed is not None:
            seed = checked_run_value("seed", seed)  # 0 <= seed <= 2**63 - 1, an integer
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(2**63 - 1))
        obs = self.session.reset(episode_seed)
        self.sources.reset()
        self._error = math.nan
        self._needs_reset = False
        observation, _, _, info = self._outcome(obs)
        return observation, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Move the formation for one step.

        Parameters
        ----------
        action : ndarray of shape (2,), or int
            The centre velocity as a fraction of v_c, or a compass index.

        Returns
        -------
        observation : dict or ndarray
            The observation after the step.
        reward : float
            The normalised mapping error's drop (plus the source bonus).
        terminated : bool
            Ω visited, or the source limit reached.
        truncated : bool
            The step budget is reached.
        info : dict
            See the module docstring.
        """
        if self._needs_reset:
            raise RuntimeError("the episode is over (or never started): call reset()")
        s = self.session
        row = s.row
        velocity = self._agent.velocity(action, row[sk.CENTRE_X : sk.CENTRE_Y + 1])
        obs = s.step(velocity)
        observation, reward, terminated, info = self._outcome(obs)
        truncated = s.at_budget
        self._needs_reset = terminated or truncated
        return observation, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An RGB frame of truth | map with the robots and the centre's path (or None).

        Returns
        -------
        ndarray of uint8, shape (H, W, 3), or None
            The frame, when ``render_mode="rgb_array"``.
        """
        if self.render_mode != "rgb_array":
            return None
        self._drawer, frame = session_frame(self._drawer, self.session, self.scenario,
                                            with_error=True)
        return frame

    def close(self) -> None:
        """Release the render figure."""
        if self._drawer is not None:
            self._drawer.close()
            self._drawer = None
