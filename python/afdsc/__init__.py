"""afdsc: adaptive fuzzy dynamic surface control and grid A* for differential-drive robots."""

from afdsc._core import BatchController, Controller, FuzzyGain, Robot, __version__

__all__ = ["BatchController", "Controller", "FuzzyGain", "Robot", "__version__"]
