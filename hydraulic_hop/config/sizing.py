"""``python -m hydraulic_hop.sizing``: its schema (the leg's smallest supply pressure a target
needs)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from hydraulic_hop.validation import check_range


@dataclass
class SizingConfig:
    # the supply pressures tried: from lowest_pressure_mpa up to each run's own (the nominal
    # 16 MPa) in steps of step_mpa, the table's resolution
    lowest_pressure_mpa: float = 6.0
    step_mpa: float = 0.5
    out: Optional[str] = None  # default outputs/sizing/<id>
    progress: bool = True

    def __post_init__(self) -> None:
        # the supply_pressure axis takes down to a tenth of the nominal supply
        check_range("lowest_pressure_mpa", self.lowest_pressure_mpa, 0.0, 100.0, low_open=True)
        check_range("step_mpa", self.step_mpa, 0.01, 10.0)
