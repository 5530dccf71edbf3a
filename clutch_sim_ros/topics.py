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
"""
from __future__ import annotations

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
