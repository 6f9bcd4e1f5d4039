"""Field checks that the configuration dataclasses share: each names the field and what was wrong with it.

A value passes when it is a real number (numpy's included), finite, and > 0 (``positive``) or ≥ 0
(``non_negative``); anything else raises ``ValueError("name: must be finite and > 0, got …")``.
"""

from __future__ import annotations

import math
import numbers


def _number(value: object) -> bool:
    return isinstance(value, numbers.Real) and math.isfinite(value)


def positive(owner: object, *names: str) -> None:
    """Checks that each named attribute of ``owner`` is a finite number > 0."""
    for name in names:
        value = getattr(owner, name)
        if not (_number(value) and value > 0):
            raise ValueError(f"{name}: must be finite and > 0, got {value!r}")


def non_negative(owner: object, *names: str) -> None:
    """Checks that each named attribute of ``owner`` is a finite number >= 0."""
    for name in names:
        value = getattr(owner, name)
        if not (_number(value) and value >= 0):
            raise ValueError(f"{name}: must be finite and >= 0, got {value!r}")


__all__ = ["non_negative", "positive"]
