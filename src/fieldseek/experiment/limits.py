"""Resource limits checked at the boundary, before anything large is allocated.

An episode preallocates its recorder: a per-step table of :data:`TABLE_COLUMNS` float64
columns, the robots' positions (K+1, N, 2) and :data:`SNAPSHOT_STACKS` stacks of (nx, ny)
float64 snapshots (truth, estimate and a per-node std), one every ``run.record_every`` steps
plus the last. :func:`episode_bytes` estimates that, :func:`check_memory` refuses a request
above a fraction of the memory the machine has available, with one line saying how much it
needs and the limit. The CLI calls the checks before any work starts; the runner may call
:func:`check_episode` too.
"""

from __future__ import annotations

import os

from fieldseek.experiment.readings import reading_bytes
from fieldseek.experiment.step_kernels import COLUMNS
from fieldseek.robots.sensors import camera_patch_side
from fieldseek.scenario import MAX_SEED, Scenario, ScenarioError

__all__ = [
    "MAX_COMPARE_SEEDS",
    "MAX_SEED",
    "MAX_SWEEP_RUNS",
    "MAX_SWEEP_SEEDS",
    "MEMORY_FRACTION",
    "ResourceLimitError",
    "available_memory",
    "check_episode",
    "check_memory",
    "comparison_bytes",
    "episode_bytes",
    "reading_slots",
    "format_bytes",
    "memory_limit",
    "simulation_bytes",
    "snapshot_count",
    "worker_count",
]

#: Most seeds ``fieldseek compare`` runs (the driver keeps every mapping-error curve).
MAX_COMPARE_SEEDS = 10_000
#: Most seeds a sweep file may ask for (the grid is streamed, the seed list is not).
MAX_SWEEP_SEEDS = 100_000
#: Most runs in one sweep (cells x seeds).
MAX_SWEEP_RUNS = 1_000_000
#: Fraction of the available memory one command may plan to use.
MEMORY_FRACTION = 0.5

#: float64 columns of the runner's per-step table (``step_kernels.COLUMNS``).
TABLE_COLUMNS = len(COLUMNS)
#: Snapshot stacks an episode keeps: truth, estimate and the per-node std.
SNAPSHOT_STACKS = 3
#: Grid-sized float64 arrays an episode holds besides its snapshots (fields and their spare
#: buffers, emission, visited map, the result's copies of the final fields).
WORKING_GRIDS = 10
#: Grid-sized arrays per ensemble member of the ``enkf`` mapper (the member and its forecast).
ENSEMBLE_COPIES = 2
#: Bytes the driver of a comparison keeps per recorded step of each run (the mapping-error
#: curve as a list of Python floats, 32 bytes, and its row in the statistics table, 8).
COMPARE_BYTES_PER_STEP = 40

_FLOAT = 8


class ResourceLimitError(ScenarioError):
    """A request would need more memory (or runs) than allowed; the message says how much."""


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human-readable text, e.g. ``"18.6 GiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024.0 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024.0
    raise AssertionError("unreachable")  # pragma: no cover


def snapshot_count(steps: int, record_every: int) -> int:
    """Number of snapshots of ``steps`` steps every ``record_every`` (and the last step).

    Computed arithmetically (``len(snapshot_steps(...))`` builds the list).

    Parameters
    ----------
    steps : int
        Step budget, >= 0.
    record_every : int
        Snapshot interval, >= 1.

    Returns
    -------
    int
        ``steps // record_every + 1``, plus one when the last step is not a multiple.
    """
    return steps // record_every + 1 + (steps % record_every != 0)


def episode_bytes(scenario: Scenario, steps: int | None = None) -> int:
    """Bytes one episode of ``scenario`` preallocates, approximately (an upper estimate).

    Parameters
    ----------
    scenario : Scenario
        The scenario (its grid, team size and ``run.record_every``).
    steps : int, optional
        Step budget K (default: ``run.steps``).

    Returns
    -------
    int
        Table (K+1, 15) and robots (K+1, N, 2) float64, the mode column, three snapshot stacks
        of (nx, ny) float64 (the runner keeps one spare snapshot), the working grids, for
        the ``enkf`` mapper two grids per ensemble member, and the reading log: (K+1) x
        :func:`reading_slots` slots, in the runner and in the result
        (:func:`~fieldseek.experiment.readings.reading_bytes`; a camera's patch makes it
        large: a 9 x 9 patch on 4 robots logs 324 readings a step, ~24 kB).
    """
    k = scenario.run.steps if steps is None else int(steps)
    rows = k + 1
    nx, ny = scenario.grid.shape
    grid = nx * ny * _FLOAT
    per_step = (2 * TABLE_COLUMNS + 2 * scenario.robots.count + 1) * _FLOAT  # table + copies
    snapshots = snapshot_count(k, scenario.run.record_every) + 1
    # An ensemble mapper's members and their forecast (the ensemble size is an option of the
    # mapper, ``[estimation.enkf] ensemble``, not of the section).
    mapper = getattr(scenario.estimation, "mapper", None)
    members = ENSEMBLE_COPIES * int(getattr(mapper, "ensemble", 0))
    return (rows * per_step + SNAPSHOT_STACKS * snapshots * grid
            + (WORKING_GRIDS + members) * grid + reading_bytes(k, reading_slots(scenario)))


def reading_slots(scenario: Scenario) -> int:
    """Reading slots per step of ``scenario``'s team: N, or N x a camera patch's nodes.

    Parameters
    ----------
    scenario : Scenario
        The scenario (``robots.count``, ``robots.sensing``, ``robots.camera_half_width``).

    Returns
    -------
    int
        N·S, the readings the runner logs per step at most.
    """
    robots = scenario.robots
    per = (camera_patch_side(robots.camera_half_width, scenario.grid.spacing) ** 2
           if robots.sensing == "camera" else 1)
    return robots.count * per


def simulation_bytes(scenario: Scenario, steps: int, record_every: int) -> int:
    """Bytes ``fieldseek simulate`` needs: the snapshot stack and a few working grids.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    steps : int
        Steps to simulate.
    record_every : int
        Snapshot interval.

    Returns
    -------
    int
        (T, nx, ny) float64 snapshots plus the working grids.
    """
    nx, ny = scenario.grid.shape
    grid = nx * ny * _FLOAT
    return snapshot_count(steps, record_every) * grid + WORKING_GRIDS * grid


def comparison_bytes(scenario: Scenario, runs: int, workers: int) -> int:
    """Bytes a comparison of ``runs`` episodes on ``workers`` processes needs at its peak.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    runs : int
        Episodes (strategies x seeds).
    workers : int
        Episodes running at once.

    Returns
    -------
    int
        The episodes in flight plus what the driver keeps of every run.
    """
    steps = scenario.run.steps + 1
    return workers * episode_bytes(scenario) + runs * steps * COMPARE_BYTES_PER_STEP


def available_memory() -> int | None:
    """Memory the machine has available now, bytes (None when it cannot be told).

    Returns
    -------
    int or None
        ``MemAvailable`` of ``/proc/meminfo`` on Linux (free memory plus what the page cache
        can give back), else ``os.sysconf`` of the free physical pages.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def memory_limit(fraction: float = MEMORY_FRACTION) -> int | None:
    """``fraction`` of :func:`available_memory`, bytes (None when unknown: no limit)."""
    available = available_memory()
    return None if available is None else int(available * fraction)


def check_memory(needed: int, what: str, limit: int | None = None, hint: str = "") -> None:
    """Refuse a request that needs more than ``limit`` bytes, with one line.

    Parameters
    ----------
    needed : int
        Estimated bytes.
    what : str
        What is asked, naming the option or key, e.g. ``"run --steps 1000000"``.
    limit : int, optional
        Bytes allowed (default: :func:`memory_limit`; no check when that is unknown).
    hint : str, optional
        What to change, appended to the message.

    Raises
    ------
    ResourceLimitError
        ``"<what>: needs about 18.6 GiB of memory, above the limit of 11.2 GiB (half of the
        memory available); <hint>"``.
    """
    if limit is None:
        limit = memory_limit()
        if limit is None:
            return
        of = f" ({MEMORY_FRACTION:.0%} of the memory available)"
    else:
        of = ""
    if needed > limit:
        tail = f"; {hint}" if hint else ""
        raise ResourceLimitError(f"{what}: needs about {format_bytes(needed)} of memory, above "
                                 f"the limit of {format_bytes(limit)}{of}{tail}")


def check_episode(scenario: Scenario, steps: int | None = None, *, workers: int = 1,
                  what: str | None = None, limit: int | None = None) -> int:
    """Refuse an episode (``workers`` at once) that would not fit in memory.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    steps : int, optional
        Step budget (default: ``run.steps``).
    workers : int, optional
        Episodes running at the same time.
    what : str, optional
        How the request is named in the message (default: the budget and the domain).
    limit : int, optional
        Bytes allowed (default: :func:`memory_limit`).

    Returns
    -------
    int
        The estimated bytes.

    Raises
    ------
    ResourceLimitError
        When the estimate is above the limit.
    """
    k = scenario.run.steps if steps is None else int(steps)
    needed = workers * episode_bytes(scenario, k)
    nx, ny = scenario.grid.shape
    if what is None:
        what = (f"{k} steps on domain.size = [{nx}, {ny}] with run.record_every = "
                f"{scenario.run.record_every}")
        if workers > 1:
            what += f" on {workers} workers"
    check_memory(needed, what, limit,
                 "fewer steps, a smaller domain.size or a larger run.record_every")
    return needed


def worker_count(requested: int, tasks: int, option: str = "--workers") -> tuple[int, str]:
    """Workers to start for ``tasks`` tasks, and a warning when more than the CPUs are asked.

    Parameters
    ----------
    requested : int
        Workers asked for, >= 1.
    tasks : int
        Tasks to run (at most one worker each is useful).
    option : str, optional
        The option's name, for the warning.

    Returns
    -------
    tuple of (int, str)
        ``min(requested, tasks)`` (at least 1), and a one-line note (empty when none is due).
    """
    cpus = os.cpu_count() or 1
    used = max(1, min(requested, tasks))
    note = ""
    if requested > cpus:
        note = (f"note: {option} {requested} is more than the {cpus} CPUs of this machine; "
                f"starting {used}")
        if used < requested:
            note += " (one per task)"
    return used, note
