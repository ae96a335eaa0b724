"""``proposed``'s step after a leg ends at a declared source (issue 23's jump away)."""

import numpy as np
import pytest

from fieldseek.field.grid import Grid
from fieldseek.planning.base import DeclaredSource, Observation, PlanningContext
from fieldseek.planning.destination import DestinationParams
from fieldseek.planning.proposed import ProposedPlanner, ProposedState
from fieldseek.planning.visited import VisitedMap

GRID = Grid(100, 100, 1.0)
CTX = PlanningContext(GRID, 1.0, 1.0, 3.0, np.array([10.0, 10.0]), 6.0, None)
#: A declared source south-west of the centre, and a steep significant gradient aiming at it.
DECLARED = DeclaredSource(position=np.array([30.0, 30.0]), step=10, value=8.0)
CENTRE = np.array([50.0, 50.0])
GRADIENT = np.array([-0.2, -0.2])


def arrival(step):
    """The first seek step after an EXPLORE leg, on the declared source's slope."""
    return Observation(step, CENTRE.copy(), 1.0, GRADIENT.copy(), 1e-4 * np.eye(2),
                       VisitedMap(GRID))


@pytest.mark.parametrize("away", [True, False])
def test_a_leg_ended_at_a_declared_source_jumps_away_from_it(away):
    planner = ProposedPlanner(destination=DestinationParams(away=away))
    state = ProposedState(mode="explore", sources=(DECLARED,), destination=CENTRE.copy(),
                          explore_left=0)
    toward = 0
    for seed in range(20):
        _, cmd = planner.step(state, arrival(40), CTX, np.random.default_rng(seed))
        assert cmd.mode == "explore" and cmd.destination is not None  # the rule fired
        toward += (cmd.destination - CENTRE) @ GRADIENT > 0.0
    if away:
        assert toward == 0
    else:  # Algorithm 1 alone draws toward C_u (the middle), half of it uphill here
        assert toward > 0
