"""The rig's standard test programme (plant reference §6): four operating points, 1 kHz, 2-3 s each."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..plants.valve_clutch.profiles import shift_profile, staircase_profile, step_profile

__all__ = ["TestSpec", "standard_programme"]


@dataclass(frozen=True)
class TestSpec:
    """One bench test: a file name stem, the bench's test label, the command profile and the supply set point."""

    name: str
    label: str
    profile: Callable[[], tuple[np.ndarray, np.ndarray]]
    supply_Pa: float


def standard_programme(second_supply_Pa: float) -> list[TestSpec]:
    """(1) 630 mA step + release at 10 bar, (2) staircase up/down at 10 bar, (3) TCU shift at 10 bar,
    (4) the step at another supply pressure (8 or 12 bar)."""
    bar2 = second_supply_Pa / 1e5
    return [
        TestSpec("step_10bar", "step_630mA", lambda: step_profile(duration=2.0), 1.0e6),
        TestSpec("staircase_10bar", "staircase_up_down", lambda: staircase_profile(duration=3.0), 1.0e6),
        TestSpec("shift_10bar", "tcu_shift_fastfill_ramp", lambda: shift_profile(duration=2.0), 1.0e6),
        TestSpec(f"step_{bar2:.0f}bar", "step_630mA", lambda: step_profile(duration=2.0), float(second_supply_Pa)),
    ]
