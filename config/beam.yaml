# Sandwich beam with embedded piezoelectric shear actuator and sensor: parameters AS PRINTED
# in RIG.md (Baken et al. 2025). SI units; every key names its unit. The simulator's default
# is beam_calibrated.yaml (fitted to the rig's f1 = 29.5 Hz); this file is the uncalibrated
# reference. Numbers need a decimal point (YAML 1.1), but '197e9'-style strings are accepted.
#
# Geometry: x = 0 at the clamp edge (the 30 mm clamping block is rigid and not meshed),
# x = length_m at the free tip.
beam:
  length_m: 0.219
  width_m: 0.025
facing:                              # each of the two stainless-steel facings
  thickness_m: 1.0e-3
  youngs_modulus_pa: 1.97e+11
  density_kg_m3: 8000.0
core:
  thickness_m: 0.5e-3                # h: foam tape, piezo and alumina are all 0.5 mm
  foam:                              # foam tape core, G about 13.5 MPa (E = 35 MPa)
    shear_modulus_pa: 1.35e+7
    density_kg_m3: 32.0
  spacers:                           # foam spacers near the clamp, E = 3.5 MPa, nu = 0.3
    shear_modulus_pa: 1.346e+6       # G = E / (2 (1 + nu))
    density_kg_m3: 427.37
    length_m: 0.010
    # Spacer pitch is 26 mm mid to mid; in the free length only the first spacer fits before
    # the actuator (the next, at 31 mm, would overlap it); the others sit in the clamp.
    centres_m: [0.005]
piezo:                               # actuator and sensor are identical shear patches
  length_m: 0.015
  width_m: 0.025                     # model width (35 mm built, incl. recesses)
  thickness_m: 0.5e-3
  compliance_s55_m2_per_n: 4.51e-11
  d15_m_per_v: 5.57e-10
  permittivity_f_per_m: 1.60e-8     # eps^T (at constant stress)
  density_kg_m3: 7750.0
  actuator_centre_m: 0.0388          # p: base to mid-section of the actuator
  gap_m: 0.004                       # r: air gap actuator -> sensor (no core there)
stack:                               # layers in series with each piezo (shear compliance)
  alumina:                           # isolating layer each side; G = E / (2 (1 + nu))
    thickness_m: 0.5e-3
    shear_modulus_pa: 1.352e+11
    density_kg_m3: 3700.0
    layers: 2
  glue:                              # epoxy: piezo-alumina and alumina-facing, each side
    thickness_m: 1.05e-4
    shear_modulus_pa: 8.4e+8
    density_kg_m3: 1410.0
    layers: 4
  actuator_glue_stiffness_factor: 1.0   # nominal glue
  sensor_glue_stiffness_factor: 1.0
damping:
  # Exactly one of: modal_damping_ratios (zeta per mode; later modes reuse the last entry)
  # or structural_loss_factor (eta, zeta = eta / 2 for every mode). The paper's lowered
  # structural damping zeta = 0.01, i.e. eta = 0.02:
  structural_loss_factor: 0.02
charge_amplifier:                    # sensor charge amplifier (TL074)
  feedback_capacitance_f: 22.0e-9
  feedback_resistance_ohm: 2.0e+6
mesh:
  elements_per_m: 400.0
  min_elements_per_segment: 2
