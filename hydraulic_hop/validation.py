"""Range and choice checks shared by every config schema; errors name the offending value."""

from __future__ import annotations

import math


class ConfigError(ValueError):
    """A configuration value is missing, unknown or out of range."""


def check_range(name: str, value: float, low: float = -math.inf, high: float = math.inf,
                *, low_open: bool = False, high_open: bool = False) -> None:
    """Raise ConfigError naming ``name`` unless ``low <(=) value <(=) high``."""
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open else value > high
    if too_low or too_high or (isinstance(value, float) and math.isnan(value)):
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ConfigError(f"{name}={value!r} is out of range {left}{low}, {high}{right}")


def check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{name}={value!r} is not one of {list(choices)}")
