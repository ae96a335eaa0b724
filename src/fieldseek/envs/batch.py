"""The batched environment's compiled step: B episodes stepped in one call.

:func:`batch_step_kernel` runs, for each slot ``b`` of a batch, the same compiled cores as
the single environment (the action's velocity, the runner's ``move_kernel``, the map's PDE
step, ``observe_kernel``, the observation features, the source visits and the end test), on
slot ``b`` of batch arrays ``(B, ...)``. :class:`~fieldseek.envs.vector.FieldSeekVectorEnv`
allocates them once and calls the kernel once per step (or once per thread).
"""

from __future__ import annotations

import math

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

__all__ = ["FEATURES", "MOVE", "OBSERVE", "batch_step_kernel"]

#: Bits of a slot's mode in :func:`batch_step_kernel`.
MOVE, OBSERVE, FEATURES = 1, 2, 4


@numba.njit(cache=True, nogil=True)
def batch_step_kernel(lo: int, hi: int, modes: np.ndarray, actions: FloatArray, ks: np.ndarray,
                      truths: FloatArray, maps: FloatArray, parity: np.ndarray,
                      positions: FloatArray, offsets: FloatArray, active: BoolArray,
                      normals: FloatArray, uniforms: FloatArray, readings: FloatArray,
                      kf_mean: FloatArray, kf_cov: FloatArray, kf_centre: FloatArray,
                      scratch_mean: FloatArray, scratch_cov: FloatArray, visited: BoolArray,
                      visited_sums: np.ndarray, tables: FloatArray, robots: FloatArray,
                      floats: FloatArray, ints: np.ndarray, process_noise: FloatArray,
                      stencil: FloatArray, perimeter: FloatArray, flags: np.ndarray,
                      src: FloatArray, substeps: int, agent: FloatArray, crop: int,
                      box: np.ndarray, sources: FloatArray, wind: FloatArray, radius: float,
                      found: np.ndarray, found_count: np.ndarray, bonus: float,
                      errors: FloatArray, out_filter: np.ndarray, out_position: np.ndarray,
                      out_map: np.ndarray, out_visited: np.ndarray, rewards: FloatArray,
                      omega: BoolArray, bad: BoolArray, sensed_at: FloatArray,
                      fault_draws: FloatArray, frozen: FloatArray, trusted: BoolArray,
                      excluded: np.ndarray, previous: FloatArray, model_previous: FloatArray,
                      ring: FloatArray, ring_head: np.ndarray, ring_fill: np.ndarray,
                      origins: np.ndarray, seen: BoolArray) -> None:
    """One step of slots ``lo..hi-1``: move, step the map, observe, write the agent's outcome.

    It releases the GIL, so threads may run disjoint slot ranges at once. Slot ``b`` does
    what the bits of ``modes[b]`` say, in this order: ``MOVE`` (the action's velocity,
    ``move_kernel``, the map's PDE step; ``ks[b]`` advances), ``OBSERVE`` (``observe_kernel``
    at ``ks[b]`` on the shared truth) and ``FEATURES`` (the observation, source visits,
    reward and the Ω-visited test). Arrays with a leading B are per slot.

    Parameters
    ----------
    lo, hi : int
        The range of slots to step.
    modes : ndarray of int64, shape (B,)
        Bits ``MOVE | OBSERVE | FEATURES``; 0 leaves the slot alone.
    actions : ndarray, shape (B, 2)
        Fractions of v_c per axis.
    ks : ndarray of int64, shape (B,)
        Each slot's step index (advanced by ``MOVE``).
    truths : ndarray, shape (K+1, nx, ny)
        The shared true field at every step (``TruthTrajectory.stack``).
    maps : ndarray, shape (B, 2, nx, ny)
        Each slot's map and its spare buffer; ``parity[b]`` tells which holds the map.
    parity : ndarray of int64, shape (B,)
        Index of the map's buffer (flipped by each odd substep count).
    positions, offsets : ndarray, shape (B, N, 2)
        Robot positions and formation slots, domain units.
    active : ndarray of bool, shape (B, N)
        Robots still moving and reporting.
    normals, uniforms, readings : ndarray, shape (B, N) (uniforms (B, 0) without dropout)
        This step's sensor draws, and the readings' buffer.
    kf_mean, kf_cov, kf_centre, scratch_mean, scratch_cov : ndarray
        Each slot's filter belief and work buffers ((B, 6), (B, 6, 6), (B, 2), ...).
    visited : ndarray of bool, shape (B, nx, ny); visited_sums : ndarray, shape (B, 3)
        Each slot's visited map and its running sums.
    tables : ndarray, shape (B, K+1, len(COLUMNS)); robots : ndarray, shape (B, K+1, N, 2)
        Each slot's runner table and recorded positions.
    floats, ints, process_noise : ndarray
        The scenario's step-kernel settings (the same for every slot).
    stencil, perimeter, flags, src : ndarray
        The map's PDE stepper (a ``FieldStepper``'s compiled arguments).
    substeps : int
        Its substeps per step.
    agent : ndarray, shape (9,)
        ``AgentSpec.floats``.
    crop : int
        Side of the crops, nodes.
    box : ndarray of int64, shape (5,)
        ``AgentSpec.box``.
    sources : ndarray, shape (2, Q, 2)
        True sources at step 0 and their velocities.
    wind : ndarray, shape (2,)
        The field's wind.
    radius : float
        Found radius, domain units.
    found : ndarray of uint8, shape (B, Q); found_count : ndarray of int64, shape (B,)
        Sources found so far per slot.
    bonus : float
        Reward per new source.
    errors : ndarray, shape (B,)
        Each slot's normalised error at its previous step (NaN after a reset); updated.
    out_filter, out_position, out_map, out_visited : ndarray of float32
        The observations, shapes (B, 6), (B, 2), (B, c, c), (B, c, c).
    rewards : ndarray, shape (B,)
        Receives the rewards.
    omega : ndarray of bool, shape (B,)
        Receives the Ω-visited test.
    bad : ndarray of bool, shape (B,)
        Set where the step's true value or mapping error is not finite (``OBSERVE``).
    sensed_at, fault_draws, frozen, origins, seen : ndarray
        Per slot, the sensing buffers of ``observe_kernel`` (point sensors without faults:
        the batched env refuses the rest and steps single envs instead).
    trusted, excluded, previous, model_previous, ring, ring_head, ring_fill : ndarray
        Per slot, the frozen-sensor test's memory (``SensorHealth``'s arrays).
    """
    dt = floats[sk.DT]
    for b in range(lo, hi):
        m = modes[b]
        k = ks[b]
        bad[b] = False
        if m & 1:
            table = tables[b]
            vx, vy = action_velocity_kernel(actions[b, 0], actions[b, 1],
                                            table[k, sk.CENTRE_X], table[k, sk.CENTRE_Y],
                                            agent)
            v = np.empty(2)
            v[0], v[1] = vx, vy
            sk.move_kernel(positions[b], offsets[b], active[b], v, kf_mean[b], kf_cov[b],
                           kf_centre[b], scratch_mean[b], scratch_cov[b], process_noise,
                           table, k, floats)
            p = parity[b]
            for _ in range(substeps):
                _substep_kernel(maps[b, p], stencil, perimeter, flags, src, maps[b, 1 - p])
                p = 1 - p
            parity[b] = p
            k += 1
            ks[b] = k
        if m & 2:
            health = (trusted[b], excluded[b], previous[b], model_previous[b], ring[b],
                      ring_head[b], ring_fill[b])
            sk.observe_kernel(truths[k], maps[b, parity[b]], positions[b], active[b], normals[b],
                              uniforms[b], readings[b], kf_mean[b], kf_cov[b],
                              kf_centre[b], scratch_mean[b], scratch_cov[b], visited[b],
                              visited_sums[b], tables[b], robots[b], k, floats, ints,
                              sensed_at[b], fault_draws[b], frozen[b], health, origins[b],
                              seen[b])
            row = tables[b, k]
            bad[b] = not (math.isfinite(row[sk.VALUE_TRUE])
                          and math.isfinite(row[sk.MAPPING_ERROR]))
        if m & 4:
            row = tables[b, k]
            packed = np.empty(8)
            packed[0], packed[1], packed[2] = kf_mean[b, 0], kf_mean[b, 1], kf_mean[b, 2]
            packed[3], packed[4], packed[5] = row[sk.VALUE_STD], kf_cov[b, 1, 1], kf_cov[b, 2, 2]
            packed[6], packed[7] = row[sk.CENTRE_X], row[sk.CENTRE_Y]
            features_into(packed, maps[b, parity[b]], visited[b], crop, agent, out_filter[b],
                          out_position[b], out_map[b], out_visited[b])
            new = 0
            if found_count[b] < found.shape[1]:
                new = source_visits_kernel(row[sk.CENTRE_X], row[sk.CENTRE_Y], k * dt,
                                           sources[0], sources[1], wind, radius, found[b])
                found_count[b] += new
            e = row[sk.NORMALIZED_ERROR]
            drop = errors[b] - e
            rewards[b] = (drop if math.isfinite(drop) else 0.0) + bonus * new
            errors[b] = e
            omega[b] = omega_visited_kernel(visited[b], visited_sums[b, 0], box)
