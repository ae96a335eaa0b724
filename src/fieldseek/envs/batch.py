"""The batched environment's compiled step: B episodes' buffers, stepped in one call.

:func:`batch_step_kernel` runs, for each slot ``b`` of a batch, the same compiled cores as
the single environment (the action's velocity, the runner's ``move_kernel``, the map's PDE
step, ``observe_kernel``, the observation features, the source visits and the end test), on
slot ``b`` of batch arrays ``(B, ...)``. The per-slot state travels in the step kernels' named
tuples (:class:`~fieldseek.experiment.step_kernels.Team`,
:class:`~fieldseek.experiment.step_kernels.SensorBuffers`, ...) with a leading B on every
array; the kernel hands slot ``b``'s views to the step kernels in the same tuples. What only
the batch has is grouped here. :class:`~fieldseek.envs.vector.FieldSeekVectorEnv` allocates
all of them once and calls the kernel once per step (or once per thread).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from fieldseek.agent.features import (
    action_velocity_kernel,
    features_into,
    omega_visited_kernel,
    source_visits_kernel,
)
from fieldseek.experiment import step_kernels as sk
from fieldseek.field.grid import BoolArray, FloatArray
from fieldseek.field.pde import _substep_kernel
from fieldseek.planning.visited import VisitedBuffers
from fieldseek.robots.sensor_health import HealthBuffers

__all__ = ["FEATURES", "MOVE", "OBSERVE", "AgentSettings", "MapStepper", "SlotControl",
           "SlotMaps", "SlotOutputs", "SlotRewards", "batch_step_kernel"]

#: Bits of a slot's mode in :func:`batch_step_kernel`.
MOVE, OBSERVE, FEATURES = 1, 2, 4


class SlotControl(NamedTuple):
    """What each slot does in a call, and at which step it is.

    Parameters
    ----------
    modes : ndarray of int64, shape (B,)
        Bits ``MOVE | OBSERVE | FEATURES``; 0 leaves the slot alone.
    actions : ndarray, shape (B, 2)
        The actions: fractions of v_c per axis.
    steps : ndarray of int64, shape (B,)
        Each slot's step index k (advanced by ``MOVE``).
    """

    modes: np.ndarray
    actions: FloatArray
    steps: np.ndarray


class SlotMaps(NamedTuple):
    """Each slot's reconstruction and its spare buffer (the PDE step ping-pongs them).

    Parameters
    ----------
    buffers : ndarray, shape (B, 2, nx, ny)
        The map and the spare buffer of each slot, concentration units.
    parity : ndarray of int64, shape (B,)
        Index of the buffer holding the map (flipped by each substep).
    """

    buffers: FloatArray
    parity: np.ndarray


class MapStepper(NamedTuple):
    """The map's PDE stepper as compiled code takes it (a ``FieldStepper``'s arrays).

    Parameters
    ----------
    stencil : ndarray, shape (3, 3)
        The interior stencil of one substep (dimensionless weights).
    perimeter : ndarray, shape (3,)
        ``(d, cx, cy)``: the substep's diffusion number and Courant numbers.
    flags : ndarray of int64, shape (4,)
        Five-point stencil, scheme code, boundary code, use of the source term.
    src : ndarray, shape (nx, ny) or (1, 1)
        Source term per substep, concentration units (``(1, 1)`` when there is none).
    substeps : int
        Substeps per step.
    """

    stencil: FloatArray
    perimeter: FloatArray
    flags: np.ndarray
    src: FloatArray
    substeps: int


class AgentSettings(NamedTuple):
    """The agent's observation, reward and end test: the same for every slot.

    Parameters
    ----------
    floats : ndarray, shape (9,)
        ``AgentSpec.floats`` (the observation's scales and the action's speed).
    crop : int
        Side of the map and visited crops, nodes.
    box : ndarray of int64, shape (5,)
        ``AgentSpec.box`` (the node box of the Ω-visited test).
    sources : ndarray, shape (2, Q, 2)
        The true sources at step 0, domain units, and their velocities, domain units per
        time.
    wind : ndarray, shape (2,)
        The field's wind, domain units per time.
    radius : float
        Found radius, domain units.
    bonus : float
        Reward per newly found source.
    """

    floats: FloatArray
    crop: int
    box: np.ndarray
    sources: FloatArray
    wind: FloatArray
    radius: float
    bonus: float


class SlotRewards(NamedTuple):
    """Each slot's memory for its reward.

    Parameters
    ----------
    found : ndarray of uint8, shape (B, Q)
        The true sources found so far.
    found_count : ndarray of int64, shape (B,)
        How many.
    errors : ndarray, shape (B,)
        The normalised mapping error at the slot's previous step (NaN after a reset).
    """

    found: np.ndarray
    found_count: np.ndarray
    errors: FloatArray


class SlotOutputs(NamedTuple):
    """What a call returns to the agent, per slot.

    Parameters
    ----------
    filter_obs, position_obs : ndarray of float32, shapes (B, 6) and (B, 2)
        The observation's filter features and position.
    map_obs, visited_obs : ndarray of float32, shape (B, c, c)
        The observation's map and visited crops.
    rewards : ndarray, shape (B,)
        The rewards.
    omega : ndarray of bool, shape (B,)
        The Ω-visited test.
    bad : ndarray of bool, shape (B,)
        Set where the step's true value or mapping error is not finite (``OBSERVE``).
    """

    filter_obs: np.ndarray
    position_obs: np.ndarray
    map_obs: np.ndarray
    visited_obs: np.ndarray
    rewards: FloatArray
    omega: BoolArray
    bad: BoolArray


@numba.njit(cache=True, nogil=True)
def batch_step_kernel(lo: int, hi: int, control: SlotControl, truths: FloatArray,
                      maps: SlotMaps, team: sk.Team, sensors: sk.SensorBuffers,
                      belief: sk.FilterBuffers, health: HealthBuffers,
                      visited: VisitedBuffers, record: sk.Record,
                      settings: sk.KernelSettings, stepper: MapStepper, agent: AgentSettings,
                      memory: SlotRewards, out: SlotOutputs) -> None:
    """One step of slots ``lo..hi-1``: move, step the map, observe, write the agent's outcome.

    It releases the GIL, so threads may run disjoint slot ranges at once. Slot ``b`` does
    what the bits of ``control.modes[b]`` say, in this order: ``MOVE`` (the action's
    velocity, ``move_kernel``, the map's PDE step; the slot's step advances), ``OBSERVE``
    (``observe_kernel`` at that step on the shared truth) and ``FEATURES`` (the observation,
    source visits, reward and the Ω-visited test).

    Each group may come as its named tuple or as a plain tuple of its fields in order: the
    env passes plain tuples, which numba's dispatcher types in ~5 µs for the whole call
    against ~13 µs for the named tuples (it reads a named tuple's class and field names on
    every call) and ~4 µs for the same arrays one by one; the kernel names them first thing.

    Parameters
    ----------
    lo, hi : int
        The range of slots to step.
    control : SlotControl
        Modes, actions and step indices.
    truths : ndarray, shape (K+1, nx, ny)
        The shared true field at every step (``TruthTrajectory.stack``).
    maps : SlotMaps
        Each slot's map and spare buffer.
    team, sensors, belief, health, visited, record : named tuples
        Each slot's robots, sensor buffers (point sensors without faults: the batched env
        refuses the rest and steps single envs instead), filter, frozen-sensor memory,
        visited map and runner record, as the step kernels take them with a leading B.
    settings : KernelSettings
        The scenario's step-kernel settings (the same for every slot).
    stepper : MapStepper
        The map's PDE stepper.
    agent : AgentSettings
        The observation, reward and end-test settings.
    memory : SlotRewards
        Each slot's sources found and last error, updated.
    out : SlotOutputs
        Receives the observations, rewards and flags.
    """
    control, maps, stepper = SlotControl(*control), SlotMaps(*maps), MapStepper(*stepper)
    team, sensors, belief = sk.Team(*team), sk.SensorBuffers(*sensors), sk.FilterBuffers(*belief)
    health, visited, record = HealthBuffers(*health), VisitedBuffers(*visited), sk.Record(*record)
    settings, agent = sk.KernelSettings(*settings), AgentSettings(*agent)
    memory, out = SlotRewards(*memory), SlotOutputs(*out)
    dt = settings.floats[sk.DT]
    modes, steps, buffers, parity = control.modes, control.steps, maps.buffers, maps.parity
    tables = record.table
    for b in range(lo, hi):
        m = modes[b]
        k = steps[b]
        out.bad[b] = False
        slot_team = sk.Team(team.positions[b], team.offsets[b], team.active[b])
        slot_belief = sk.FilterBuffers(belief.mean[b], belief.cov[b], belief.centre[b],
                                       belief.scratch_mean[b], belief.scratch_cov[b])
        if m & 1:
            table = tables[b]
            vx, vy = action_velocity_kernel(control.actions[b, 0], control.actions[b, 1],
                                            table[k, sk.CENTRE_X], table[k, sk.CENTRE_Y],
                                            agent.floats)
            v = np.empty(2)
            v[0], v[1] = vx, vy
            sk.move_kernel(slot_team, v, slot_belief, table, k, settings)
            p = parity[b]
            for _ in range(stepper.substeps):
                _substep_kernel(buffers[b, p], stepper.stencil, stepper.perimeter,
                                stepper.flags, stepper.src, buffers[b, 1 - p])
                p = 1 - p
            parity[b] = p
            k += 1
            steps[b] = k
        if m & 2:
            sk.observe_kernel(
                truths[k], buffers[b, parity[b]], k, slot_team,
                sk.SensorBuffers(sensors.normals[b], sensors.uniforms[b],
                                 sensors.fault_draws[b], sensors.readings[b],
                                 sensors.sensed_at[b], sensors.frozen[b], sensors.origins[b],
                                 sensors.seen[b]),
                slot_belief,
                HealthBuffers(health.trusted[b], health.excluded_step[b], health.previous[b],
                              health.model_previous[b], health.ring[b], health.ring_head[b],
                              health.ring_fill[b]),
                VisitedBuffers(visited.mask[b], visited.sums[b]),
                sk.Record(tables[b], record.robots[b], record.log_values[b],
                          record.log_at[b], record.log_status[b]), settings)
            row = tables[b, k]
            out.bad[b] = not (math.isfinite(row[sk.VALUE_TRUE])
                              and math.isfinite(row[sk.MAPPING_ERROR]))
        if m & 4:
            row = tables[b, k]
            mean, cov = belief.mean[b], belief.cov[b]
            packed = np.empty(8)
            packed[0], packed[1], packed[2] = mean[0], mean[1], mean[2]
            packed[3], packed[4], packed[5] = row[sk.VALUE_STD], cov[1, 1], cov[2, 2]
            packed[6], packed[7] = row[sk.CENTRE_X], row[sk.CENTRE_Y]
            features_into(packed, buffers[b, parity[b]], visited.mask[b], agent.crop,
                          agent.floats, out.filter_obs[b], out.position_obs[b], out.map_obs[b],
                          out.visited_obs[b])
            new = 0
            found, found_count = memory.found, memory.found_count
            if found_count[b] < found.shape[1]:
                new = source_visits_kernel(row[sk.CENTRE_X], row[sk.CENTRE_Y], k * dt,
                                           agent.sources[0], agent.sources[1], agent.wind,
                                           agent.radius, found[b])
                found_count[b] += new
            e = row[sk.NORMALIZED_ERROR]
            drop = memory.errors[b] - e
            out.rewards[b] = (drop if math.isfinite(drop) else 0.0) + agent.bonus * new
            memory.errors[b] = e
            out.omega[b] = omega_visited_kernel(visited.mask[b], visited.sums[b, 0], agent.box)
