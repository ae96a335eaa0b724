"""The native batched environment: B episodes of one scenario in one compiled call per step.

:class:`FieldSeekVectorEnv` is what ``gymnasium.make_vec("fieldseek/FieldSeek-v0",
num_envs=B, vectorization_mode="vector_entry_point")`` builds. Its episodes are the
single environment's (:class:`~fieldseek.envs.single.FieldSeekEnv`): same seeds, same
actions, the same observations, rewards and flags (tested against B single environments).

How it is fast. Each slot's episode is a session of the runner's loop
(:class:`~fieldseek.experiment.session.EpisodeSession`), built on reset; its array state is
then moved into slot ``b`` of batch arrays ``(B, ...)``, and every step is one call of
:func:`~fieldseek.envs.batch.batch_step_kernel`, which runs for every slot the same compiled
cores as the single environment: the action's velocity, the runner's ``move_kernel``, the
map's PDE step, ``observe_kernel``, the observation features, the source visits and the end
test. The true field depends on the scenario alone, so it is stepped once per step index and
shared by all B episodes (:class:`~fieldseek.experiment.session.TruthTrajectory`). With
``threads=2`` two threads each run the kernel on half of the slots (it releases the GIL).
Python does only what is per slot and cheap: each episode's sensor draws from its own
generator, resets, and the robot loss of ``robots.failure_step`` (then the step takes two
calls, around it).

A mapper other than ``paper`` (or a truth trajectory too large to keep) has no compiled
path: the environment then steps B single environments in turn (same results, no speed-up).

Autoreset follows Gymnasium 1.x: ``autoreset_mode="next_step"`` (default; the step after an
episode ends resets that slot, ignores its action, and returns its first observation with
reward 0), ``"same_step"`` (the slot resets at once; ``info["final_obs"]`` and
``info["final_info"]`` hold the last observation and info) or ``"disabled"`` (reset slots
with ``reset(options={"reset_mask": mask})``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from fieldseek.agent.features import COMPASS, ActionKind, AgentSpec, Layout, SourceTracker
from fieldseek.envs._common import (
    FrameDrawer,
    action_space,
    check_render_mode,
    env_mapper,
    make_scenario,
    observation_space,
    reward_bonus,
)
from fieldseek.envs.batch import (
    FEATURES,
    MOVE,
    OBSERVE,
    AgentSettings,
    MapStepper,
    SlotControl,
    SlotMaps,
    SlotOutputs,
    SlotRewards,
    batch_step_kernel,
)
from fieldseek.envs.single import FieldSeekEnv
from fieldseek.estimation.mapper import fused_fill
from fieldseek.experiment import step_kernels as sk
from fieldseek.experiment.session import EpisodeSession, TruthTrajectory
from fieldseek.field.grid import BoolArray, FloatArray
from fieldseek.planning.visited import VisitedBuffers
from fieldseek.robots.sensor_health import FROZEN_WINDOW, HealthBuffers
from fieldseek.scenario import Scenario
from fieldseek.scenario.schema import checked_run_value

__all__ = ["FieldSeekVectorEnv"]


_MODE_NAMES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP,
               "disabled": AutoresetMode.DISABLED}


def _autoreset_mode(mode: str | AutoresetMode) -> AutoresetMode:
    """An autoreset mode from its enum, its value (``"NextStep"``) or ``"next_step"``."""
    if isinstance(mode, AutoresetMode):
        return mode
    if mode in _MODE_NAMES:
        return _MODE_NAMES[mode]
    return AutoresetMode(mode)


class FieldSeekVectorEnv(VectorEnv):
    """B episodes of one scenario stepped together (see the module docstring).

    Parameters
    ----------
    num_envs : int
        Number of episodes B.
    scenario : str or Scenario, optional
        As :class:`~fieldseek.envs.single.FieldSeekEnv` (and every keyword below).
    overrides : mapping, optional
        Dotted scenario keys to override.
    steps : int, optional
        Step budget.
    crop : int, optional
        Side of the crops, nodes.
    action : {"continuous", "discrete"}, optional
        Action kind.
    observation : {"dict", "flat"}, optional
        Observation layout.
    source_bonus : float, optional
        Reward per true source found.
    value_scale : float, optional
        Concentration scale of the observation.
    method : str or None, optional
        Reconstruction method (default None: the scenario's ``estimation.method``, the map
        ``fieldseek run`` draws and scores). ``"paper"`` is the cheap one (~40 µs a step,
        compiled in the batched env); choosing a mapper other than the scenario's warns
        (:class:`~fieldseek.envs._common.MapperChoiceWarning`). The one in use is
        ``env.mapper_name`` and ``info["mapper"]``.
    render_mode : {"rgb_array"}, optional
        ``render()`` returns one frame per episode.
    autoreset_mode : {"next_step", "same_step", "disabled"} or AutoresetMode, optional
        Gymnasium's autoreset mode (default next-step).
    threads : int, optional
        Threads that step disjoint ranges of slots at once (default 1: one compiled call per
        step). The kernel releases the GIL; the slots are independent, so the results do not
        depend on it.
    """

    def __init__(self, num_envs: int = 1, scenario: str | Scenario = "paper", *,
                 overrides: Mapping[str, Any] | None = None, steps: int | None = None,
                 crop: int = 15, action: ActionKind = "continuous",
                 observation: Layout = "dict", source_bonus: float = 0.0,
                 value_scale: float | None = None, method: str | None = None,
                 render_mode: str | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 threads: int = 1) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs = {num_envs}: must be >= 1")
        self.num_envs = int(num_envs)
        self.scenario = make_scenario(scenario, overrides, steps)
        self.mapper_name = env_mapper(self.scenario, method, type(self).__name__)
        self.scenario = self.scenario.with_overrides({"estimation.method": self.mapper_name})
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {"render_modes": ["rgb_array"], "render_fps": 8,
                         "autoreset_mode": self.autoreset_mode}
        self.render_mode = check_render_mode(render_mode, ["rgb_array"])
        if threads < 1:
            raise ValueError(f"threads = {threads}: must be >= 1")
        self.threads = int(threads)
        self._agent = AgentSpec.from_scenario(self.scenario, crop=crop, value_scale=value_scale,
                                              layout=observation, action=action)
        self.source_bonus = reward_bonus(source_bonus)
        self.single_observation_space = observation_space(self._agent)
        self.single_action_space = action_space(self._agent)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        kwargs = {"crop": crop, "action": action, "observation": observation,
                  "source_bonus": source_bonus, "value_scale": value_scale, "method": None}
        self._env_kwargs = kwargs
        limit = self.scenario.planner.source_limit
        self.source_limit = limit if limit > 0 else None
        self.budget = self.scenario.run.steps
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._done = np.zeros(self.num_envs, dtype=bool)
        self._drawer: FrameDrawer | None = None
        self._truth = TruthTrajectory(self.scenario, self.budget)
        # The slots keep no snapshots (nothing reads them): one at the start and the end.
        quiet = self.scenario.with_overrides({"run.record_every": self.budget})
        self._sessions = [EpisodeSession(quiet, truth=self._truth)
                          for _ in range(self.num_envs)]
        self._sensor_rngs: list[np.random.Generator] = []
        r = self.scenario.robots
        plain_sensors = (r.sensing != "camera" and r.outlier_rate == 0.0 and r.stuck_step == 0
                         and r.burst_dropout == 0.0)  # their state is per episode, not batched
        self.compiled = (fused_fill(self._sessions[0].mapper) is not None
                         and self._truth.cacheable and plain_sensors)
        self._envs: list[FieldSeekEnv] = []
        if self.compiled:
            self._allocate()
        else:
            self._envs = [FieldSeekEnv(self.scenario, **kwargs)  # type: ignore[arg-type]
                          for _ in range(self.num_envs)]

    def __repr__(self) -> str:
        """The scenario, the batch and, loudly, the mapper the reward is measured on."""
        return (f"<FieldSeekVectorEnv num_envs={self.num_envs} scenario={self.scenario.name!r} "
                f"mapper={self.mapper_name!r} compiled={self.compiled}>")

    @property
    def agent_spec(self) -> AgentSpec:
        """The observation and action convention."""
        return self._agent

    # -- batch arrays -------------------------------------------------------------------

    def _allocate(self) -> None:
        """The batch arrays, grouped as :func:`batch_step_kernel` takes them."""
        sc, n_env = self.scenario, self.num_envs
        n, (nx, ny), k1 = sc.robots.count, sc.grid.shape, self.budget + 1
        self._control = SlotControl(np.zeros(n_env, dtype=np.int64), np.zeros((n_env, 2)),
                                    np.zeros(n_env, dtype=np.int64))
        self._modes, self._actions, self._ks = self._control
        self._maps = SlotMaps(np.zeros((n_env, 2, nx, ny)), np.zeros(n_env, dtype=np.int64))
        self._team = sk.Team(np.zeros((n_env, n, 2)), np.zeros((n_env, n, 2)),
                             np.ones((n_env, n), dtype=bool))
        # Point sensors without faults (the only ones batched): one reading slot per robot.
        self._sensors = sk.SensorBuffers(
            normals=np.zeros((n_env, n)),
            uniforms=np.zeros((n_env, n if sc.robots.dropout > 0.0 else 0)),
            fault_draws=np.zeros((n_env, 0)), readings=np.zeros((n_env, n)),
            sensed_at=np.zeros((n_env, n, 2)), frozen=np.full((n_env, 1), np.nan),
            origins=np.zeros((n_env, n, 2), dtype=np.int64),
            seen=np.zeros((n_env, 1, 1), dtype=np.bool_))
        self._belief = sk.FilterBuffers(np.zeros((n_env, 6)), np.zeros((n_env, 6, 6)),
                                        np.zeros((n_env, 2)), np.zeros((n_env, 6)),
                                        np.zeros((n_env, 6, 6)))
        self._health = HealthBuffers(
            trusted=np.ones((n_env, n), dtype=np.bool_),
            excluded_step=np.full((n_env, n), -1, dtype=np.int64),
            previous=np.zeros((n_env, n)), model_previous=np.zeros((n_env, n)),
            ring=np.zeros((n_env, n, FROZEN_WINDOW, 2)),
            ring_head=np.zeros((n_env, n), dtype=np.int64),
            ring_fill=np.zeros((n_env, n), dtype=np.int64))
        self._visited = VisitedBuffers(np.zeros((n_env, nx, ny), dtype=bool),
                                       np.zeros((n_env, 3), dtype=np.int64))
        self._record = sk.Record(np.zeros((n_env, k1, len(sk.COLUMNS))),
                                 np.zeros((n_env, k1, n, 2)),
                                 # no reading log in a batch: zero rows
                                 np.zeros((n_env, 0, 0)), np.zeros((n_env, 0, 0, 2)),
                                 np.zeros((n_env, 0, 0), dtype=np.int8))
        tracker, agent = SourceTracker(sc), self._agent
        self._agent_settings = AgentSettings(
            agent.floats, agent.crop, agent.box, np.stack([tracker.starts, tracker.velocities]),
            tracker.wind, tracker.radius, self.source_bonus)
        self._memory = SlotRewards(np.zeros((n_env, tracker.starts.shape[0]), dtype=np.uint8),
                                   np.zeros(n_env, dtype=np.int64), np.full(n_env, np.nan))
        self._rewards = np.zeros(n_env)
        self._omega = np.zeros(n_env, dtype=bool)
        self._bad = np.zeros(n_env, dtype=bool)
        self._pool: ThreadPoolExecutor | None = None
        self._obs_buffers(self._agent.crop)
        # From the first loop adopted: its map stepper and the step kernels' settings.
        self._stepper: MapStepper | None = None
        self._settings: sk.KernelSettings | None = None
        self._kernel_groups: tuple[Any, ...] = ()

    def _obs_buffers(self, c: int) -> None:
        n = self.num_envs  # every slot's entries are written before they are returned
        self._set_obs((np.empty((n, 6), np.float32), np.empty((n, 2), np.float32),
                       np.empty((n, c, c), np.float32), np.empty((n, c, c), np.float32)))

    def _set_obs(self, obs: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> None:
        """Take ``obs`` as the buffers of the next observations (and of the kernel's outputs)."""
        self._obs = obs
        self._out = SlotOutputs(*obs, self._rewards, self._omega, self._bad)
        self._out_fields = tuple(self._out)

    def _adopt(self, b: int, session: EpisodeSession) -> None:
        """Move a freshly reset session's state into slot ``b`` and point its loop there."""
        loop = session.loop
        if self._stepper is None:
            st = loop.map_state.stepper
            self._stepper = MapStepper(st._stencil, st._perimeter, st._flags, st._src,
                                       st.substeps)
            self._settings = loop.settings
            # The kernel's arguments but the outputs, each group as a plain tuple: see
            # batch_step_kernel for why.
            self._kernel_groups = (
                tuple(self._control), self._truth.stack, tuple(self._maps), tuple(self._team),
                tuple(self._sensors), tuple(self._belief), tuple(self._health),
                tuple(self._visited), tuple(self._record), tuple(self._settings),
                tuple(self._stepper), tuple(self._agent_settings), tuple(self._memory))
        self._ks[b] = 0
        self._maps.buffers[b, 0] = loop.map_state.mean
        self._maps.parity[b] = 0
        for name, stack in zip(sk.Team._fields, self._team, strict=True):
            stack[b] = getattr(loop, name)
            setattr(loop, name, stack[b])  # the loop's robot loss then acts on the slot
        belief = self._belief
        belief.mean[b], belief.cov[b], belief.centre[b] = loop.kf_mean, loop.kf_cov, loop.kf_centre
        self._visited.mask[b], self._visited.sums[b] = loop.visited_buffers
        self._record.table[b, 0] = loop.rec.table[0]
        self._record.robots[b, 0] = loop.rec.robots[0]
        loop.rec.table = self._record.table[b]
        h = loop.health  # its memory moves into the slot; the loop then uses the slot's
        for name, stack in zip(HealthBuffers._fields, self._health, strict=True):
            stack[b] = getattr(h, name)
            setattr(h, name, stack[b])
        loop.bind_kernel_groups()
        self._memory.found[b] = 0
        self._memory.found_count[b] = 0
        self._memory.errors[b] = np.nan

    def _run_kernel(self) -> None:
        """One compiled call over every slot (or one per thread over disjoint slot ranges)."""
        assert self._stepper is not None
        # Typed loosely: the groups travel as plain tuples, which the kernel's signature
        # (named tuples) cannot be checked against.
        args: tuple[Any, ...] = (*self._kernel_groups, self._out_fields)
        n, parts = self.num_envs, min(self.threads, self.num_envs)
        if parts == 1:
            batch_step_kernel(0, n, *args)
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(parts - 1, thread_name_prefix="fieldseek-batch")
        cuts = [n * i // parts for i in range(parts + 1)]
        futures = [self._pool.submit(batch_step_kernel, cuts[i], cuts[i + 1], *args)
                   for i in range(1, parts)]
        batch_step_kernel(cuts[0], cuts[1], *args)
        for future in futures:
            future.result()

    # -- Gymnasium API --------------------------------------------------------------------

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int | np.integer):
            first = checked_run_value("seed", seed)
            return [checked_run_value("seed", first + i) for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"{len(seeds)} seeds for num_envs = {self.num_envs}")
        return [None if s is None else checked_run_value("seed", s) for s in seeds]

    def _episode_seed(self, b: int, seed: int | None) -> int:
        """The episode seed of slot ``b``, drawn as ``FieldSeekEnv.reset`` draws it."""
        if seed is not None or self._rngs[b] is None:
            self._rngs[b], _ = seeding.np_random(seed)
        if seed is not None:
            return int(seed)
        rng = self._rngs[b]
        assert rng is not None
        return int(rng.integers(2**63 - 1))

    def _reset_slot(self, b: int, seed: int | None) -> None:
        session = self._sessions[b]
        session.reset(self._episode_seed(b, seed))
        self._adopt(b, session)
        if len(self._sensor_rngs) < self.num_envs:
            self._sensor_rngs = [s.loop.sensor_rng if s._loop is not None else
                                 np.random.default_rng() for s in self._sessions]
        self._sensor_rngs[b] = session.loop.sensor_rng

    def _draw(self, stepping: np.ndarray) -> None:
        """Each stepping slot's sensor draws for its next step, from its own generator."""
        normals, uniforms = self._sensors.normals, self._sensors.uniforms
        dropout = uniforms.shape[1] > 0
        rngs = self._sensor_rngs
        for b in np.flatnonzero(stepping).tolist():
            rng = rngs[b]
            rng.standard_normal(out=normals[b])
            if dropout:
                rng.random(out=uniforms[b])

    def _fresh_obs(self) -> None:
        c = self._agent.crop
        self._obs_buffers(c)

    def _observation(self) -> Any:
        f, p, m, v = self._obs
        if self._agent.layout == "flat":
            n = self.num_envs
            return np.concatenate([f, p, m.reshape(n, -1), v.reshape(n, -1)], axis=1)
        return {"filter": f, "position": p, "map": m, "visited": v}

    def _infos(self, mask: BoolArray | None = None) -> dict[str, Any]:
        rows = self._record.table[np.arange(self.num_envs), self._ks]
        ones = np.ones(self.num_envs, dtype=bool) if mask is None else mask.copy()
        info: dict[str, Any] = {
            "mapping_error": rows[:, sk.MAPPING_ERROR].copy(),
            "normalized_error": rows[:, sk.NORMALIZED_ERROR].copy(),
            "coverage": rows[:, sk.COVERAGE].copy(),
            "sources_found": self._memory.found_count.copy(), "step": self._ks.copy(),
            "mapper": np.full(self.num_envs, self.mapper_name)}
        for key in list(info):
            info[f"_{key}"] = ones
        return info

    def _check_finite(self) -> None:
        """Raise the runner's error for a slot whose truth or map stopped being finite."""
        if not self._bad.any():
            return
        for b in np.flatnonzero(self._bad).tolist():
            k = int(self._ks[b])
            loop = self._sessions[b].loop
            loop.truth = self._truth.at(k)
            loop.map_state.mean = self._maps.buffers[b, self._maps.parity[b]]
            loop._check_finite(k, self._record.table[b, k])

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Reset every slot (or, with ``options={"reset_mask": mask}``, the masked ones).

        Parameters
        ----------
        seed : int or sequence of int, optional
            ``seed + b`` for slot b, or one seed per slot (None: drawn).
        options : dict, optional
            ``{"reset_mask": ndarray of bool, shape (B,)}`` resets only those slots.

        Returns
        -------
        observations : dict or ndarray
            The batched observations.
        info : dict
            Batched infos (each key with its ``_key`` mask).
        """
        seeds = self._seeds(seed)
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (self.num_envs,) or not mask.any():
                raise ValueError("options['reset_mask'] must be a bool array of shape (B,) "
                                 "with at least one True")
        if not self.compiled:
            return self._fallback_reset(seeds, mask)
        f, p, m, v = self._obs
        self._set_obs((f.copy(), p.copy(), m.copy(), v.copy()))  # slots left alone keep theirs
        for b in np.flatnonzero(mask).tolist():
            self._reset_slot(b, seeds[b])
        self._modes[:] = np.where(mask, FEATURES, 0)
        self._run_kernel()
        self._done[mask] = False
        return self._observation(), self._infos(mask)

    def step(self, actions: Any) -> tuple[Any, FloatArray, BoolArray, BoolArray,
                                          dict[str, Any]]:
        """Step every slot (autoresetting as the autoreset mode says).

        Parameters
        ----------
        actions : ndarray, shape (B, 2) or (B,)
            One action per slot.

        Returns
        -------
        observations : dict or ndarray
            The batched observations.
        rewards : ndarray, shape (B,)
            The rewards.
        terminated, truncated : ndarray of bool, shape (B,)
            The end flags.
        info : dict
            Batched infos.
        """
        if not self.compiled:
            return self._fallback_step(actions)
        n = self.num_envs
        self._set_actions(actions)
        resetting = self._done.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else (
            np.zeros(n, dtype=bool))
        if self.autoreset_mode == AutoresetMode.DISABLED and self._done.any():
            raise RuntimeError("slots whose episode ended must be reset first "
                               "(autoreset_mode='disabled')")
        stepping = ~resetting
        self._fresh_obs()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            # slots not stepped keep nothing of their last observation: they are reset
            for b in np.flatnonzero(resetting).tolist():
                self._reset_slot(b, None)
        self._truth.at(int(self._ks[stepping].max(initial=0)) + 1)
        self._draw(stepping)
        failure = self.scenario.robots.failure_step
        failing = stepping & (self._ks + 1 == failure) if failure > 0 else None
        if failing is not None and failing.any():
            self._modes[:] = np.where(stepping, MOVE, 0)
            self._run_kernel()
            for b in np.flatnonzero(failing).tolist():
                self._sessions[b].loop._fail_robot_if_due(failure)
            self._modes[:] = np.where(stepping, OBSERVE | FEATURES, FEATURES)
        else:
            self._modes[:] = np.where(stepping, MOVE | OBSERVE | FEATURES, FEATURES)
        self._run_kernel()
        self._check_finite()
        rewards = np.where(stepping, self._rewards, 0.0)
        terminated = stepping & self._terminated()
        truncated = stepping & (self._ks >= self.budget)
        infos = self._infos()
        done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            infos = self._same_step_reset(done, infos)
        self._done = done if self.autoreset_mode != AutoresetMode.SAME_STEP else (
            np.zeros(n, dtype=bool))
        return self._observation(), rewards, terminated, truncated, infos

    def _terminated(self) -> BoolArray:
        term = self._omega.copy()
        if self.source_limit is not None:
            term |= self._memory.found_count >= self.source_limit
        return term

    def _set_actions(self, actions: Any) -> None:
        raw = np.asarray(actions)
        if self._agent.action == "discrete":
            if raw.dtype.kind not in "iu":
                raise TypeError(f"discrete actions must be integers 0..{len(COMPASS) - 1} "
                                f"(got {raw.dtype})")
            index = raw.reshape(self.num_envs).astype(np.int64)
            if ((index < 0) | (index >= len(COMPASS))).any():
                raise ValueError(f"discrete actions must lie in 0..{len(COMPASS) - 1}")
            np.take(COMPASS, index, axis=0, out=self._actions)
            return
        if raw.dtype.kind not in "biuf":
            raise TypeError(f"actions must hold real numbers (got {raw.dtype})")
        a = raw.astype(np.float64)
        if a.shape != (self.num_envs, 2):
            raise ValueError(f"actions of shape {a.shape}: expected ({self.num_envs}, 2)")
        if not np.isfinite(a).all():
            raise ValueError("non-finite action")
        self._actions[:] = a

    def _same_step_reset(self, done: BoolArray, infos: dict[str, Any]) -> dict[str, Any]:
        """Record the final observations and infos of the ended slots, then reset them."""
        n = self.num_envs
        final_obs = np.full(n, None, dtype=object)
        final_info = np.full(n, None, dtype=object)
        flat = self._observation()
        for b in np.flatnonzero(done).tolist():
            final_obs[b] = (flat[b].copy() if self._agent.layout == "flat"
                            else {k: v[b].copy() for k, v in flat.items()})
            final_info[b] = {k: v[b].item() for k, v in infos.items() if not k.startswith("_")}
            self._reset_slot(b, None)
        self._modes[:] = np.where(done, FEATURES, 0)
        self._run_kernel()
        infos = self._infos()
        infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
        infos["final_info"], infos["_final_info"] = final_info, done.copy()
        return infos

    # -- the uncompiled path (B single environments) --------------------------------------

    def _fallback_reset(self, seeds: list[int | None],
                        mask: BoolArray) -> tuple[Any, dict[str, Any]]:
        self._last = getattr(self, "_last", [None] * self.num_envs)
        self._last_info = getattr(self, "_last_info", [{}] * self.num_envs)
        for b in np.flatnonzero(mask).tolist():
            self._last[b], self._last_info[b] = self._envs[b].reset(seed=seeds[b])
        self._done[mask] = False
        return self._stack(self._last), self._stack_infos(self._last_info)

    def _fallback_step(self, actions: Any) -> tuple[Any, FloatArray, BoolArray, BoolArray,
                                                    dict[str, Any]]:
        n = self.num_envs
        rewards = np.zeros(n)
        term, trunc = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        final_obs = np.full(n, None, dtype=object)
        final_info = np.full(n, None, dtype=object)
        acts = np.asarray(actions)
        for b, env in enumerate(self._envs):
            if self._done[b] and self.autoreset_mode == AutoresetMode.NEXT_STEP:
                self._last[b], self._last_info[b] = env.reset()
                continue
            if self._done[b]:
                raise RuntimeError("slots whose episode ended must be reset first")
            obs, rewards[b], term[b], trunc[b], info = env.step(acts[b])
            self._last[b], self._last_info[b] = obs, info
            if (term[b] or trunc[b]) and self.autoreset_mode == AutoresetMode.SAME_STEP:
                final_obs[b], final_info[b] = obs, info
                self._last[b], self._last_info[b] = env.reset()
        done = term | trunc
        self._done = done if self.autoreset_mode != AutoresetMode.SAME_STEP else (
            np.zeros(n, dtype=bool))
        infos = self._stack_infos(self._last_info)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
        return self._stack(self._last), rewards, term, trunc, infos

    def _stack(self, obs: list[Any]) -> Any:
        if self._agent.layout == "flat":
            return np.stack(obs)
        return {k: np.stack([o[k] for o in obs]) for k in obs[0]}

    def _stack_infos(self, infos: list[dict[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key in infos[0]:
            out[key] = np.array([i[key] for i in infos])
            out[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return out

    # -- rendering ------------------------------------------------------------------------

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One RGB frame per episode (truth | map with the robots), or None.

        Returns
        -------
        tuple of ndarray of uint8, shape (H, W, 3), or None
            With ``render_mode="rgb_array"``.
        """
        if self.render_mode != "rgb_array":
            return None
        if not self.compiled:
            frames = []
            for env in self._envs:
                env.render_mode = "rgb_array"
                frame = env.render()
                assert frame is not None
                frames.append(frame)
            return tuple(frames)
        if self._drawer is None:
            vmax = float(np.abs(self._truth.initial).max()) or 1.0
            self._drawer = FrameDrawer(self.scenario.grid, self.scenario.name, vmax)
        out = []
        for b in range(self.num_envs):
            k = int(self._ks[b])
            table = self._record.table[b]
            path = table[: k + 1, sk.CENTRE_X : sk.CENTRE_Y + 1]
            e = float(table[k, sk.MAPPING_ERROR])
            out.append(self._drawer.draw(self._truth.at(k),
                                         self._maps.buffers[b, self._maps.parity[b]],
                                         self._team.positions[b], path,
                                         f"episode {b}, k = {k}, e_M = {e:.0f}"))
        return tuple(out)

    def close_extras(self, **kwargs: Any) -> None:
        """Release the render figure and the worker threads."""
        if self.compiled and self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        if self._drawer is not None:
            self._drawer.close()
            self._drawer = None
        for env in self._envs:
            env.close()
