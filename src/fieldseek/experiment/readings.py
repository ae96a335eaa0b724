"""The reading log: every reading of an episode, as columns (``EpisodeResult.readings``).

A reading is one sensor value at one place and time: ``time`` (s), ``robot`` (index),
``x``, ``y`` (domain units), ``value`` (concentration, as the sensor reported it; NaN where
missing), ``std`` (its noise standard deviation) and ``status``:

``READING_USED`` (0)
    Taken by the cooperative filter and handed to the mapper.
``READING_REJECTED`` (1)
    Reported, but set aside: by the sensor-health test (a robot found frozen,
    :mod:`fieldseek.robots.sensor_health`) or by the cooperative filter's innovation gate
    (:func:`fieldseek.estimation.kalman.update_in_place`). The mapper got NaN for it.
``READING_MISSING`` (2)
    No value: a dropout, a communication burst, a NaN from the sensor.

The runner preallocates the log (:class:`ReadingBuffers`: N·S slots per step, S the slots of
a robot, 1 or a camera patch's side², times K+1 steps) and its observe kernel writes each
step's row; nothing grows in the loop. A lost robot's slots and a camera's slots outside Ω
hold no reading and are left out of :class:`ReadingLog`. In ``result.nc`` the columns are the
variables ``reading_time``, ``reading_robot``, ``reading_x``, ``reading_y``,
``reading_value``, ``reading_std`` and ``reading_status`` on the dimension ``reading``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from fieldseek.field.grid import FloatArray

if TYPE_CHECKING:  # xarray loads with a result's write or read, not the episode
    import xarray as xr

__all__ = ["READING_ABSENT", "READING_MISSING", "READING_REJECTED", "READING_STATUS_NAMES",
           "READING_USED", "READING_VARIABLES", "ReadingBuffers", "ReadingLog",
           "reading_bytes"]

#: Status codes of a reading (``reading_status``'s CF ``flag_values``).
READING_USED, READING_REJECTED, READING_MISSING = 0, 1, 2
#: A log slot that holds no reading (a lost robot's, a camera slot outside Ω): dropped.
READING_ABSENT = -1
#: ``flag_meanings`` of ``reading_status``, in code order.
READING_STATUS_NAMES = ("used", "rejected", "missing")

#: (column, netCDF variable, units, long name) of every column of the log.
READING_VARIABLES: tuple[tuple[str, str, str, str], ...] = (
    ("time", "reading_time", "s", "time of the reading"),
    ("robot", "reading_robot", "1", "index of the robot that took the reading"),
    ("x", "reading_x", "m", "x position of the reading"),
    ("y", "reading_y", "m", "y position of the reading"),
    ("value", "reading_value", "1", "reading as the sensor reported it (NaN: missing)"),
    ("std", "reading_std", "1", "noise standard deviation of the reading"),
    ("status", "reading_status", "1", "whether the reading was used, rejected or missing"),
)
#: Bytes a logged slot costs while the episode runs (value, position, status) and in the
#: result (five float64 columns, an int64 and an int8).
_SLOT_BYTES, _READING_BYTES = 8 + 16 + 1, 6 * 8 + 1


def reading_bytes(steps: int, slots: int) -> int:
    """Bytes the reading log of an episode takes: its buffers and the result's columns.

    Parameters
    ----------
    steps : int
        Step budget K.
    slots : int
        Reading slots per step, N·S.

    Returns
    -------
    int
        ``(K+1) · N·S`` times the bytes of a slot and of a kept reading (upper estimate).
    """
    return (steps + 1) * slots * (_SLOT_BYTES + _READING_BYTES)


@dataclass(frozen=True)
class ReadingLog:
    """Every reading of a run as columns of equal length R (in step, then slot order).

    Attributes
    ----------
    time : ndarray, shape (R,)
        Time of each reading, time units (step k at ``k · dt``).
    robot : ndarray of int64, shape (R,)
        Index of the robot that took it.
    x, y : ndarray, shape (R,)
        Where it was taken, domain units.
    value : ndarray, shape (R,)
        The value as reported, concentration units (NaN where missing).
    std : ndarray, shape (R,)
        Its noise standard deviation, concentration units.
    status : ndarray of int8, shape (R,)
        ``READING_USED``, ``READING_REJECTED`` or ``READING_MISSING``.
    """

    time: FloatArray
    robot: np.ndarray
    x: FloatArray
    y: FloatArray
    value: FloatArray
    std: FloatArray
    status: np.ndarray

    @classmethod
    def empty(cls) -> ReadingLog:
        """A log of no readings."""
        f = np.zeros(0)
        return cls(f, np.zeros(0, np.int64), f, f, f, f, np.zeros(0, np.int8))

    def __len__(self) -> int:
        """Number of readings R."""
        return int(self.time.shape[0])

    @property
    def positions(self) -> FloatArray:
        """``[x, y]`` of each reading, shape (R, 2), domain units."""
        return np.stack([self.x, self.y], axis=1)

    def counts(self) -> dict[str, int]:
        """Readings per status name, e.g. ``{"used": 1204, "rejected": 0, "missing": 0}``."""
        return {name: int(np.count_nonzero(self.status == code))
                for code, name in enumerate(READING_STATUS_NAMES)}

    def equals(self, other: ReadingLog) -> bool:
        """True when every column is identical (NaN equal to NaN), dtypes included."""
        for f in fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if a.shape != b.shape or a.dtype != b.dtype or not np.array_equal(
                    a, b, equal_nan=a.dtype.kind == "f"):
                return False
        return True

    def data_vars(self) -> dict[str, xr.DataArray]:
        """The log as netCDF variables on the dimension ``reading`` (CF attributes)."""
        import xarray as xr

        out: dict[str, xr.DataArray] = {}
        for column, name, units, long in READING_VARIABLES:
            attrs: dict[str, Any] = {"long_name": long}
            if column == "status":
                attrs["flag_values"] = np.arange(len(READING_STATUS_NAMES), dtype=np.int8)
                attrs["flag_meanings"] = " ".join(READING_STATUS_NAMES)
            else:
                attrs["units"] = units
            out[name] = xr.DataArray(getattr(self, column), dims="reading", attrs=attrs)
        return out

    @classmethod
    def from_dataset(cls, ds: xr.Dataset) -> ReadingLog:
        """The log held by a dataset's ``reading_*`` variables (see :meth:`data_vars`).

        Parameters
        ----------
        ds : xarray.Dataset
            A loaded dataset with every variable of :data:`READING_VARIABLES`.

        Returns
        -------
        ReadingLog
            Its columns with the log's dtypes.
        """
        dtypes = {"robot": np.int64, "status": np.int8}
        return cls(**{column: np.asarray(ds[name].values, dtype=dtypes.get(column, np.float64))
                      for column, name, *_ in READING_VARIABLES})


class ReadingBuffers(NamedTuple):
    """The runner's preallocated reading log: one row per step, one column per slot.

    The observe kernel writes row k (``Record``'s last three fields,
    :mod:`fieldseek.experiment.step_kernels`).

    Parameters
    ----------
    values : ndarray, shape (K+1, N·S)
        Readings as reported, concentration units (NaN where missing).
    at : ndarray, shape (K+1, N·S, 2)
        Where each was taken, domain units.
    status : ndarray of int8, shape (K+1, N·S)
        A status code, or ``READING_ABSENT``.
    """

    values: FloatArray
    at: FloatArray
    status: np.ndarray

    @classmethod
    def allocate(cls, rows: int, slots: int) -> ReadingBuffers:
        """Buffers for ``rows`` steps of ``slots`` slots (every slot absent until written)."""
        return cls(np.full((rows, slots), np.nan), np.full((rows, slots, 2), np.nan),
                   np.full((rows, slots), READING_ABSENT, dtype=np.int8))

    def logged(self, steps: int, per_robot: int, dt: float, noise_std: float) -> ReadingLog:
        """The readings of steps ``0..steps-1`` as a :class:`ReadingLog`.

        Parameters
        ----------
        steps : int
            Steps recorded (K+1 for a whole episode).
        per_robot : int
            Slots S per robot (slot s belongs to robot ``s // S``).
        dt : float
            Step length, time units.
        noise_std : float
            The sensors' noise standard deviation, concentration units.

        Returns
        -------
        ReadingLog
            The slots that hold a reading, in step then slot order.
        """
        step, slot = np.nonzero(self.status[:steps] != READING_ABSENT)
        at = self.at[step, slot]
        return ReadingLog(time=step.astype(np.float64) * float(dt),
                          robot=(slot // per_robot).astype(np.int64),
                          x=at[:, 0].copy(), y=at[:, 1].copy(),
                          value=self.values[step, slot],
                          std=np.full(step.shape[0], float(noise_std)),
                          status=self.status[step, slot].astype(np.int8))
