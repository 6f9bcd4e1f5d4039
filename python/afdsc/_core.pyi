# Type stub for afdsc._core: the planning part (issue 4). The controller classes are declared by their owner.
from typing import Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

class NoPathError(RuntimeError):
    """No path joins the start to the goal on this grid."""

class ExpansionLimitError(NoPathError):
    """The search gave up after max_expansions expansions."""

class PlanResult:
    @property
    def path(self) -> npt.NDArray[np.int64]:
        """(K, 2) array of (row, col), start and reached goal included."""
    @property
    def cost(self) -> float: ...
    @property
    def expansions(self) -> int: ...
    @property
    def goal(self) -> Tuple[int, int]: ...

def plan(
    grid: Union[npt.NDArray[np.bool_], npt.NDArray[np.uint8]],
    start: Sequence[int],
    goal: Sequence[int],
    *,
    diagonal: bool = True,
    corner_cutting: bool = False,
    algorithm: str = "astar",
    cost_multiplier: float = 2.0,
    allow_unknown: bool = False,
    goal_tolerance: float = 0.0,
    max_expansions: Optional[int] = None,
) -> PlanResult: ...
