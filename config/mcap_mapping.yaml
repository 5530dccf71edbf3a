# Bench-log column <-> MCAP topic mapping, used by `clutch-sim convert` (CSV <-> MCAP), by
# `read_log()` on .mcap files / rosbag2 directories (so `clutch-sim simulate`, `bench_replay` and
# `diagnose` accept MCAP), and by the recorder's docs. Columns are the SI names a CSV column is
# converted to on reading (`p_clutch_bar` -> `p_clutch_Pa`, see io/benchlog.py); topic names are
# those of clutch_sim_ros/topics.py. See docs/mcap.md.
#
# columns.<si column>:
#   topics: topics that carry it, in priority order. Writing (CSV -> MCAP) uses the first one;
#           reading uses the first one present in the bag (so a HIL recording holding both the
#           bench replay's /bench/pressure and the plant's /clutch/pressure reads p_clutch_Pa from
#           the bench topic, and a pure sim recording from the plant topic).
#   type:   ROS 2 message type (pkg/msg/Type) of those topics.
#   field:  the message field holding the value (SI unit, no scaling anywhere).
#   index:  (optional) element of an array field (std_msgs/Float64MultiArray), read-only mapping.
#
# A CSV column with no entry here goes to `<extra_prefix><si column>` as std_msgs/msg/Float64 and
# comes back under the same name, so the round trip is lossless for every column.
# FluidPressure messages are stamped (header.stamp) with the sample time; every message's MCAP
# log_time is the sample time in ns. The CSV `# key: value` lines become the MCAP metadata record
# `metadata_record`; `info_record` holds the column order and time base needed to rebuild the CSV.
version: 1
time_column: time_s
metadata_record: bench_log
info_record: clutch_sim_bench_log
extra_prefix: /bench/column/
columns:
  current_cmd_A:
    topics: [/bench/current_cmd, /clutch/current_cmd]
    type: std_msgs/msg/Float64
    field: data
  p_supply_Pa:
    topics: [/bench/supply_pressure, /clutch/supply_pressure]
    type: sensor_msgs/msg/FluidPressure
    field: fluid_pressure
  p_clutch_Pa:
    topics: [/bench/pressure, /clutch/pressure]
    type: sensor_msgs/msg/FluidPressure
    field: fluid_pressure
  p_reduced_Pa:
    topics: [/clutch/reduced_pressure]
    type: sensor_msgs/msg/FluidPressure
    field: fluid_pressure
  x_spool_m:
    topics: [/clutch/state]
    type: std_msgs/msg/Float64MultiArray
    field: data
    index: 0
  x_piston_m:
    topics: [/clutch/state]
    type: std_msgs/msg/Float64MultiArray
    field: data
    index: 1
  q_valve_m3s:
    topics: [/clutch/state]
    type: std_msgs/msg/Float64MultiArray
    field: data
    index: 2
  current_A:
    topics: [/clutch/state]
    type: std_msgs/msg/Float64MultiArray
    field: data
    index: 3
  v_spool_mps:
    topics: [/clutch/state]
    type: std_msgs/msg/Float64MultiArray
    field: data
    index: 4
