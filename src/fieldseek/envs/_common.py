"""What the single, batched and multi-agent environments share: scenarios, spaces, frames."""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces

from fieldseek.agent.features import COMPASS, AgentSpec
from fieldseek.checks import MAX_REAL
from fieldseek.field.grid import FloatArray, Grid
from fieldseek.scenario import Scenario, load_scenario

__all__ = ["FrameDrawer", "action_space", "check_render_mode", "env_mapper", "make_scenario",
           "observation_space", "real_action", "reward_bonus", "session_frame"]


def check_render_mode(render_mode: Any, modes: Any) -> Any:
    """``render_mode`` when it is None or one of ``modes``; else a ValueError naming it.

    Parameters
    ----------
    render_mode : object
        The argument given.
    modes : sequence of str
        The modes the environment supports (``metadata["render_modes"]``).

    Returns
    -------
    str or None
        ``render_mode``.

    Raises
    ------
    ValueError
        For any other value (``"human"`` is not supported: there is no window).
    """
    if render_mode is not None and render_mode not in modes:
        shown = ", ".join(repr(m) for m in modes)
        raise ValueError(f"render_mode={render_mode!r}: expected None or {shown} (no window is "
                         "drawn; render() returns an RGB array)")
    return render_mode


def reward_bonus(source_bonus: Any) -> float:
    """``source_bonus`` as a float; a ValueError/TypeError naming it unless finite and sane.

    Parameters
    ----------
    source_bonus : float
        Reward per true source found.

    Returns
    -------
    float
        The bonus.

    Raises
    ------
    TypeError, ValueError
        For a non-number, or a number that is not finite or beyond ``±MAX_REAL``.
    """
    if isinstance(source_bonus, bool) or not isinstance(source_bonus, numbers.Real):
        raise TypeError(f"source_bonus={source_bonus!r}: must be a real number")
    bonus = float(source_bonus)
    if not (math.isfinite(bonus) and abs(bonus) <= MAX_REAL):
        raise ValueError(f"source_bonus={source_bonus!r}: must be a finite number within "
                         f"±{MAX_REAL:g}")
    return bonus


def real_action(action: Any, who: str = "action") -> np.ndarray:
    """A continuous action as a float64 array of shape (2,), refusing non-real values.

    Parameters
    ----------
    action : array_like, shape (2,)
        The action given.
    who : str, optional
        What it is, for the message (``"action of robot_0"``).

    Returns
    -------
    ndarray, shape (2,)
        The action, float64 (not yet checked for finiteness).

    Raises
    ------
    TypeError
        For complex, string, date or object values.
    ValueError
        For another shape.
    """
    a = np.asarray(action)
    if a.dtype.kind not in "biuf":
        raise TypeError(f"{who} {action!r}: must hold real numbers (got {a.dtype})")
    if a.shape != (2,):
        raise ValueError(f"{who} of shape {a.shape}: expected shape (2,)")
    return a.astype(np.float64)


class MapperChoiceWarning(UserWarning):
    """An environment reconstructs with another mapper than the scenario's (the CLI's)."""


def env_mapper(scenario: Scenario, method: str | None, env: str) -> str:
    """The mapper an environment reconstructs with, warning when it is not the CLI's.

    The reward is the drop of the normalised e_M of *this* map, so an environment whose map
    is not the one ``fieldseek run`` would draw rewards a policy for another mission: with
    ``paper`` (no source model) a policy that sits at one source scored as well as one that
    maps the field (issue 23). The default is therefore the scenario's
    ``estimation.method``; another mapper (``"paper"``, ~40 µs a step, compiled in the
    batched env) stays one argument away, announced by a :class:`MapperChoiceWarning`
    (Python shows it once per place it is raised from).

    Parameters
    ----------
    scenario : Scenario
        The environment's scenario.
    method : str or None
        The requested mapper (None: the scenario's).
    env : str
        The environment's class name, for the message.

    Returns
    -------
    str
        The mapper's name.
    """
    default = scenario.estimation.method
    if method is None or method == default:
        return default
    warnings.warn(f"{env} reconstructs with method={method!r}, not the scenario's "
                  f"estimation.method = {default!r} that `fieldseek run` uses: its reward is "
                  f"that map's error", MapperChoiceWarning, stacklevel=3)
    return method


def make_scenario(scenario: str | Scenario, overrides: Mapping[str, Any] | None = None,
                  steps: int | None = None) -> Scenario:
    """A built-in scenario by name, a TOML path or a :class:`Scenario`, with overrides.

    Parameters
    ----------
    scenario : str or Scenario
        ``"paper"``, ``"advection"``, ``"three-sources"``, a path to a TOML file, or a
        scenario object.
    overrides : mapping, optional
        Dotted keys to override (``{"robots.count": 6}``), as ``Scenario.with_overrides``.
    steps : int, optional
        Step budget (shorthand for the override ``run.steps``).

    Returns
    -------
    Scenario
        The scenario.

    Raises
    ------
    ScenarioError
        For a bad override or ``steps`` (a ValueError naming the key).
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(str(scenario))
    extra = dict(overrides or {})
    if steps is not None:
        extra["run.steps"] = steps  # checked as run.steps (an integer >= 1)
    return sc.with_overrides(extra) if extra else sc


def observation_space(spec: AgentSpec) -> spaces.Space[Any]:
    """The observation space of a spec (:mod:`fieldseek.agent.features`).

    Parameters
    ----------
    spec : AgentSpec
        The spec.

    Returns
    -------
    gymnasium.spaces.Dict or gymnasium.spaces.Box
        Float32, bounded.
    """
    low, high = spec.bounds()
    if spec.layout == "flat":
        return spaces.Box(low, high, dtype=np.float32)
    lo, hi = spec.split(low), spec.split(high)
    return spaces.Dict({key: spaces.Box(lo[key].copy(), hi[key].copy(), dtype=np.float32)
                        for key in ("filter", "position", "map", "visited")})


def action_space(spec: AgentSpec) -> spaces.Space[Any]:
    """``Box(-1, 1, (2,))`` (fractions of v_c), or ``Discrete(9)`` (:data:`COMPASS`)."""
    if spec.action == "discrete":
        return spaces.Discrete(len(COMPASS))
    return spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)


class FrameDrawer:
    """RGB frames of truth | map with the robots, as the run's GIF draws them.

    Parameters
    ----------
    grid : Grid
        The node grid.
    title : str
        Prefix of each frame's title.
    vmax : float
        Top of the colour scale, concentration units.
    method : str, optional
        The reconstruction's name, for the right panel's title.
    """

    def __init__(self, grid: Grid, title: str, vmax: float, method: str = "paper") -> None:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        from fieldseek.plotting import show_field

        self.fig, axes = plt.subplots(1, 2, figsize=(8.4, 4.2), dpi=60)
        self.title = title
        self.images, self.dots = [], []
        zero = np.zeros(grid.shape)
        for ax, label in zip(axes, ("truth", f"{method} map"), strict=True):
            show_field(ax, grid, zero, vmax)
            (dot,) = ax.plot([], [], "o", ms=3, c="red")
            self.images.append(ax.images[0])
            self.dots.append(dot)
            ax.set_title(label)
        (self.trail,) = axes[1].plot([], [], lw=0.6, c="white")

    def draw(self, truth: FloatArray, estimate: FloatArray, robots: FloatArray,
             centre_path: FloatArray, label: str) -> np.ndarray:
        """One frame.

        Parameters
        ----------
        truth, estimate : ndarray, shape (nx, ny)
            True field and map.
        robots : ndarray, shape (N, 2)
            Robot positions, domain units.
        centre_path : ndarray, shape (k+1, 2)
            The centre's path so far, domain units.
        label : str
            Appended to the title.

        Returns
        -------
        ndarray of uint8, shape (H, W, 3)
            The frame.
        """
        for img, z, dot in zip(self.images, (truth, estimate), self.dots, strict=True):
            img.set_data(z.T)
            dot.set_data(robots[:, 0], robots[:, 1])
        self.trail.set_data(centre_path[:, 0], centre_path[:, 1])
        self.fig.suptitle(f"{self.title}, {label}")
        self.fig.canvas.draw()
        rgba = np.asarray(self.fig.canvas.buffer_rgba())  # type: ignore[attr-defined]
        return np.ascontiguousarray(rgba[..., :3])

    def close(self) -> None:
        """Release the figure."""
        import matplotlib.pyplot as plt

        plt.close(self.fig)


def session_frame(drawer: FrameDrawer | None, session: Any, scenario: Scenario,
                  with_error: bool = False) -> tuple[FrameDrawer, np.ndarray]:
    """An RGB frame of a session's truth | map, robots and path (the drawer made once).

    Parameters
    ----------
    drawer : FrameDrawer or None
        The env's drawer, None on the first frame.
    session : EpisodeSession
        The running episode.
    scenario : Scenario
        Its scenario (grid and name).
    with_error : bool, optional
        Put the step's e_M in the title.

    Returns
    -------
    drawer : FrameDrawer
        The drawer to keep for the next frame.
    frame : ndarray of uint8, shape (H, W, 3)
        The frame.
    """
    from fieldseek.experiment import step_kernels as sk

    loop = session.loop
    if drawer is None:
        vmax = float(np.abs(session.initial_field).max()) or 1.0
        drawer = FrameDrawer(scenario.grid, scenario.name, vmax, session.mapper.name)
    k = session.k
    path = loop.rec.table[: k + 1, sk.CENTRE_X : sk.CENTRE_Y + 1]
    label = f"k = {k}"
    if with_error:
        label += f", e_M = {float(loop.rec.table[k, sk.MAPPING_ERROR]):.0f}"
    return drawer, drawer.draw(loop.truth, loop.map_state.mean, loop.positions, path, label)
