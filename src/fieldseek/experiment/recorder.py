"""The episode's recorder: per-step table, robot positions, modes and the snapshot stacks.

It observes the loop and never feeds anything back. The snapshot stacks are the largest
arrays an episode holds, so they are lean: of ``run.precision`` (float32 unless asked; the
final fields stay float64 in the result), no σ stack for a mapper without σ, and above
:data:`STREAM_SNAPSHOT_BYTES` in all they are streamed to an unlinked temporary file instead
of held in memory (a 400-step 1000² episode of a mapper with σ holds 3 × 42 float32 grids,
504 MB). A streamed stack reaches the result as a read-only ``numpy.memmap`` of that file:
the pages load when read (writing ``result.nc``, a figure), and the operating system may
drop them again.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from typing import IO

import numpy as np

from fieldseek.experiment import step_kernels as sk
from fieldseek.experiment.readings import ReadingBuffers
from fieldseek.field.grid import FloatArray
from fieldseek.truth import snapshot_steps

__all__ = ["STREAM_SNAPSHOT_BYTES", "Recorder", "SnapshotStack"]

#: Snapshot stacks above this many bytes in all are streamed to disk (a 300² float32
#: episode of 300 steps holds 3 × 32 grids, 35 MB, in memory; 1000² at 400 steps streams).
STREAM_SNAPSHOT_BYTES = 256 * 2**20


class SnapshotStack:
    """Slots of one (nx, ny) field: in memory, or streamed to an unlinked temporary file.

    Parameters
    ----------
    slots : int
        Slots to reserve.
    shape : tuple of int
        ``(nx, ny)`` of each slot.
    dtype : numpy.dtype
        Their floating type.
    stream : bool
        Write the slots to a temporary file rather than keep them in memory.
    """

    def __init__(self, slots: int, shape: tuple[int, int], dtype: np.dtype,
                 stream: bool) -> None:
        self.shape, self.dtype = shape, np.dtype(dtype)
        self.slot_bytes = shape[0] * shape[1] * self.dtype.itemsize
        self.memory: FloatArray | None = None
        self.file: IO[bytes] | None = None
        if stream:  # unlinked at once: gone with the last mapping of it
            self.file = tempfile.TemporaryFile(prefix="fieldseek-snapshots-")  # noqa: SIM115
            self.file.truncate(slots * self.slot_bytes)
        else:
            self.memory = np.zeros((slots, *shape), self.dtype)

    @property
    def streamed(self) -> bool:
        """Whether the slots live in a file."""
        return self.file is not None

    def put(self, slot: int, field: FloatArray) -> None:
        """Store a field in a slot, converted to the stack's type.

        Parameters
        ----------
        slot : int
            Slot index.
        field : ndarray, shape (nx, ny)
            The field, concentration units.
        """
        if self.memory is not None:
            self.memory[slot] = field
            return
        assert self.file is not None
        self.file.seek(slot * self.slot_bytes)
        self.file.write(np.ascontiguousarray(field, dtype=self.dtype).data)

    def first(self, count: int) -> FloatArray:
        """The first ``count`` slots, shape (count, nx, ny) (a view: no copy).

        Parameters
        ----------
        count : int
            Slots filled, at least 1.

        Returns
        -------
        ndarray or numpy.memmap
            The slots; read-only when streamed.
        """
        if self.memory is not None:
            return self.memory[:count]
        assert self.file is not None
        self.file.flush()
        return np.memmap(self.file, dtype=self.dtype, mode="r", shape=(count, *self.shape))


@dataclass
class Recorder:
    """Preallocated per-step arrays and the snapshot stacks of one episode."""

    table: FloatArray  # (K+1, len(COLUMNS)): the scalars of each step, see step_kernels
    robots: FloatArray
    mode: np.ndarray  # dtype object: a planner's mode names are free strings
    snapshot_marks: list[int]
    truth_snapshots: SnapshotStack
    estimate_snapshots: SnapshotStack
    std_snapshots: SnapshotStack | None
    log: ReadingBuffers  # every slot's reading of every step, written by the observe kernel
    snapshots_taken: int = 0

    @classmethod
    def allocate(cls, steps: int, robots: int, shape: tuple[int, int], record_every: int,
                 precision: str = "float64", with_std: bool = True,
                 reading_slots: int = 0) -> Recorder:
        """Reserve the arrays of a ``steps``-step episode.

        Parameters
        ----------
        steps : int
            Step budget K.
        robots : int
            Team size N.
        shape : tuple of int
            The grid's ``(nx, ny)``.
        record_every : int
            Snapshot interval, steps.
        precision : {"float32", "float64"}, optional
            The stacks' floating type (``run.precision``).
        with_std : bool, optional
            Keep a σ stack (False for a mapper without σ).
        reading_slots : int, optional
            Readings a step can hold (robots × readings per robot), for the reading log.

        Returns
        -------
        Recorder
            Its stacks in memory, or streamed when they exceed
            :data:`STREAM_SNAPSHOT_BYTES` in all.
        """
        n = steps + 1
        marks = snapshot_steps(steps, record_every)
        slots, dtype = len(marks) + 1, np.dtype(precision)
        stacks = 2 + int(with_std)
        stream = stacks * slots * shape[0] * shape[1] * dtype.itemsize > STREAM_SNAPSHOT_BYTES
        stack = [SnapshotStack(slots, shape, dtype, stream) for _ in range(stacks)]
        return cls(np.zeros((n, len(sk.COLUMNS))), np.zeros((n, robots, 2)),
                   np.empty(n, dtype=object), marks, stack[0], stack[1],
                   stack[2] if with_std else None, ReadingBuffers.allocate(n, reading_slots))

    def column(self, index: int, n: int) -> FloatArray:
        """Steps 0..n-1 of one column of the table.

        Parameters
        ----------
        index : int
            Column index (``step_kernels.COLUMNS``).
        n : int
            Steps to take.

        Returns
        -------
        ndarray, shape (n,)
            A contiguous copy.
        """
        return self.table[:n, index].copy()

    def pair(self, first: int, n: int) -> FloatArray:
        """Steps 0..n-1 of two adjacent columns (x, y).

        Parameters
        ----------
        first : int
            Index of the x column; y is the next.
        n : int
            Steps to take.

        Returns
        -------
        ndarray, shape (n, 2)
            A copy.
        """
        return self.table[:n, first : first + 2].copy()

    def snapshot(self, truth: FloatArray, estimate: FloatArray,
                 std: FloatArray | None) -> None:
        """Store the fields of this step in the next slot.

        Parameters
        ----------
        truth, estimate : ndarray, shape (nx, ny)
            True field and map, concentration units.
        std : ndarray, shape (nx, ny), or None
            The map's σ (stored when the recorder keeps a σ stack).
        """
        slot = self.snapshots_taken
        self.truth_snapshots.put(slot, truth)
        self.estimate_snapshots.put(slot, estimate)
        if self.std_snapshots is not None and std is not None:
            self.std_snapshots.put(slot, std)
        self.snapshots_taken += 1
