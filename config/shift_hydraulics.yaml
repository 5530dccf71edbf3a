# shift_hydraulics: seed 002's shift hydraulic system. Parameters and uncertain ranges are the plant's
# declared nominals (clutch_sim_ros/plants/shift_hydraulics/params.py, docs/plants/shift_hydraulics.md).
plant: shift_hydraulics
solver:
  substeps: 1
  jacobian_reuse: true    # 52 states: keep the Jacobian/LU across steps while Newton converges with it
