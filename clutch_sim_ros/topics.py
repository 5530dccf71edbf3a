"""Topic names shared by every node, the recorder, the CAN bridge and the tests (one place to change them).

Types (all from PyPI-installable interface packages), SI units:

| topic                     | type                              | unit  | QoS          |
|---------------------------|-----------------------------------|-------|--------------|
| /clutch/current_cmd       | std_msgs/Float64                  | A     | reliable, 10 |
| /clutch/supply_cmd        | std_msgs/Float64                  | Pa    | reliable, 10 |
| /clutch/pressure          | sensor_msgs/FluidPressure         | Pa    | sensor data  |
| /clutch/reduced_pressure  | sensor_msgs/FluidPressure         | Pa    | sensor data  |
| /clutch/supply_pressure   | sensor_msgs/FluidPressure         | Pa    | sensor data  |
| /clutch/state             | std_msgs/Float64MultiArray        | SI    | sensor data  |
| /clutch/current_applied   | std_msgs/Float64                  | A     | sensor data  |
| /clutch/shift_request     | std_msgs/Float64MultiArray        | Pa, s | reliable, 10 |
| /bench/current_cmd        | std_msgs/Float64                  | A     | reliable, 10 |
| /bench/pressure           | sensor_msgs/FluidPressure         | Pa    | sensor data  |
| /bench/supply_pressure    | sensor_msgs/FluidPressure         | Pa    | sensor data  |
| /diagnostics              | diagnostic_msgs/DiagnosticArray   | -     | reliable, 10 |
| /clock                    | rosgraph_msgs/Clock               | s     | reliable, 10 |

Any other plant of the plant protocol: `/<namespace>/<signal topic or name>` for each input and output, the
state vector on `/<namespace>/state` and the applied commands on `/<namespace>/<input>_applied` (the wet
clutch's names above are exactly that for its namespace `clutch`).
"""
from __future__ import annotations

from typing import Any

CURRENT_CMD = "/clutch/current_cmd"
SUPPLY_CMD = "/clutch/supply_cmd"
PRESSURE = "/clutch/pressure"
REDUCED_PRESSURE = "/clutch/reduced_pressure"
SUPPLY_PRESSURE = "/clutch/supply_pressure"
STATE = "/clutch/state"  # [x_spool_m, x_piston_m, q_valve_m3s, current_A, v_spool_mps]
STATE_FIELDS = ("x_spool_m", "x_piston_m", "q_valve_m3s", "current_A", "v_spool_mps")
SHIFT_REQUEST = "/clutch/shift_request"
# the current the plant actually applied in its last step (command after the watchdog), published with the pressure
CURRENT_APPLIED = "/clutch/current_applied"
BENCH_CURRENT_CMD = "/bench/current_cmd"
BENCH_PRESSURE = "/bench/pressure"
BENCH_SUPPLY_PRESSURE = "/bench/supply_pressure"
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"


def namespace_of(model: Any, override: str = "") -> str:
    """The topic namespace of a plant ('/clutch' for the wet clutch): `override`, else the plant's own."""
    ns = (override or getattr(model, "namespace", "") or model.id).strip("/")
    return "/" + ns


def plant_topic(ns: str, signal: Any) -> str:
    """The topic of a plant input or output signal under the namespace `ns`."""
    return f"{ns.rstrip('/')}/{(signal.topic or signal.name).strip('/')}"


def applied_topic(ns: str, signal: Any) -> str:
    """Where the plant node publishes a command input as applied (after the watchdog): current_cmd ->
    current_applied."""
    base = (signal.topic or signal.name).strip("/")
    base = base[:-4] if base.endswith("_cmd") else base
    return f"{ns.rstrip('/')}/{base}_applied"


def plant_topics(model: Any, override: str = "") -> list[str]:
    """Every topic the node set publishes for a plant: its inputs and outputs under its namespace, the state
    vector and applied commands, the bench replay's topics, /diagnostics and /clock."""
    ns = namespace_of(model, override)
    names = [plant_topic(ns, s) for s in model.inputs] + [plant_topic(ns, s) for s in model.outputs
                                                         if s.measured or s.topic]
    names += [f"{ns}/state"] + [applied_topic(ns, s) for s in model.inputs if s.role == "command"]
    names += [f"/bench{ns}/{(s.topic or s.name).strip('/')}" for s in model.outputs if s.measured]
    names += [f"/bench{ns}/{(model.inputs[0].topic or model.inputs[0].name).strip('/')}", DIAGNOSTICS, CLOCK]
    return list(dict.fromkeys(names))
