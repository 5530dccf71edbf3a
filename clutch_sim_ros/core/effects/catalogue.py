"""The built-in candidate catalogue: effect id -> (module, class), imported lazily by the registry.

Every entry augments the one physics core (core/kernel.py hooks or input/output transforms) with 1-3
bounded physical parameters; each module's docstring gives the physics, seed and log signature
(docs/effects.md collects them). With every parameter at its `default` the plant is exactly the nominal one (the strength parameter defaults to its "off" value 0);
each class has a `typical` dict of a representative, visible strength (a good fit start).
"""

from __future__ import annotations

__all__ = ["CATALOGUE"]

_P = "clutch_sim_ros.core.effects."

CATALOGUE: dict[str, tuple[str, str]] = {
    "dead_time": (_P + "dead_time", "DeadTime"),
    "coil_dynamics": (_P + "coil_dynamics", "CoilDynamics"),
    "spool_friction": (_P + "spool_friction", "SpoolFriction"),
    "leakage": (_P + "leakage", "Leakage"),
    "supply_sag": (_P + "supply_sag", "SupplySag"),
    "line_dynamics": (_P + "line_dynamics", "LineDynamics"),
    "entrained_air": (_P + "entrained_air", "EntrainedAir"),
    "current_deadband": (_P + "current_deadband", "CurrentDeadband"),
    "sensor_lag": (_P + "sensor_lag", "SensorLag"),
    "seal_friction": (_P + "seal_friction", "SealFriction"),
    "solenoid_dynamics": (_P + "solenoid_dynamics", "SolenoidDynamics"),
}
