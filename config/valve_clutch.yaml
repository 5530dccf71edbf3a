# Nominal solenoid pressure-reducing valve + wet clutch (shared/plant-reference.md §4). SI units, gauge pressures.
# Loaded into clutch_sim_ros.core.params.ModelConfig: unknown or missing keys are errors.
parameters:
  rho: 850.0            # kg/m^3      ATF density
  beta: 1.6e9           # Pa          bulk modulus, valve sensing chambers (seeds 001/003)
  dp_tr: 5.0e3          # Pa          laminar transition of the orifice law N8
  tau_f: 3.0e-3         # s           coil-current low-pass filter (seed 003)
  k_a: 2.64e-3          # N m^2/A^2   magnetic force constant (seed 001 eq. 1, halved)
  k_b: 1.0e-2           # m           magnetic air-gap offset (seed 001)
  M_v: 25.0e-3          # kg          spool + armature mass
  K_e: 5000.0           # N/m         spring + flow-force rate
  F_0: 1.62             # N           spring preload
  c_v: 2.0              # N s/m       viscous spool damping
  x_max: 1.0e-3         # m           hard stops at +/- x_max
  K_stop: 1.0e6         # N/m         stop contact stiffness
  D_stop: 100.0         # N s/m       stop contact damping
  A_C: 1.20e-5          # m^2         sensing chamber C area
  A_D: 0.48e-5          # m^2         sensing chamber D area
  V_C: 7.53e-7          # m^3         chamber C volume
  V_D: 1.04e-6          # m^3         chamber D volume
  G_C: 3.9e-12          # m^3/(s Pa)  laminar restrictor to chamber C
  G_D: 5.4e-12          # m^3/(s Pa)  laminar restrictor to chamber D
  w: 3.0e-3             # m           metering area gradient
  C_d: 0.70             # -           discharge coefficient
  A_leak: 3.0e-8        # m^2         edge leakage area
  A_p: 7.75e-4          # m^2         clutch piston area
  V_dead: 4.0e-6        # m^3         fill volume (stage 1)
  p_fill: 5.0e3         # Pa          end-of-fill pressure
  V0: 2.0e-5            # m^3         clutch chamber volume
  k_s: 3.0e8            # Pa          effective bulk modulus of the clutch circuit
  F_r0: 93.0            # N           reset-spring preload
  k_r: 2.0e4            # N/m         reset-spring rate
  x_c: 2.0e-3           # m           piston stroke to plate contact
  k_pack: 6.0e5         # N/m         plate-pack stiffness (stage 4)
  w_s: 500.0            # Pa          stage blending width
  p_t: 0.0              # Pa          tank pressure (gauge)
  p_s_nominal: 1.0e6    # Pa          supply used when a log carries no p_supply column (not in the reference table)

# Uncertain parameters: the real rig lies within [min, max] (plant reference §4).
uncertain:
  k_a:    {min: 2.508e-3, max: 2.772e-3}   # +/- 5 %
  F_0:    {min: 1.458,    max: 1.782}      # +/- 10 %
  C_d:    {min: 0.644,    max: 0.756}      # +/- 8 %
  c_v:    {min: 1.8,      max: 2.2}        # +/- 10 %
  V_dead: {min: 3.6e-6,   max: 4.4e-6}     # +/- 10 %
  k_pack: {min: 5.4e5,    max: 6.6e5}      # +/- 10 %

# Fast fixed-step integrator (L-stable 2-stage SDIRK on the clutch oil volume).
solver:
  substeps: 1           # internal steps per output sample (NRMSE vs Radau 1e-9: ~0.005 %)
  max_halvings: 8       # step-halving fallback depth on a Newton failure
  newton_tol: 1.0e-3    # scaled Newton increment norm
  newton_max_iter: 10

# Missing-physics effects added to the nominal plant: {effect_id: {param: value}} (see docs/effects.md).
effects: {}
