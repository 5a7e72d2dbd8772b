# Calibrated sandwich-beam config, written by `shearpiezo model calibrate`.
# Started from beam.yaml; see the calibration block at the end for
# what was adopted, what was fitted, the targets and the residual.
# Damping: zeta_1 is the rig value (half-power bandwidth); the later
# modal damping ratios are assumptions (no measurement), the last one
# applying to all higher modes.
beam:
  length_m: 0.219
  width_m: 0.025
facing:
  thickness_m: 0.001
  youngs_modulus_pa: 197000000000.0
  density_kg_m3: 8000.0
core:
  thickness_m: 0.0005
  foam:
    shear_modulus_pa: 606909.3740978272
    density_kg_m3: 32.0
  spacers:
    shear_modulus_pa: 1346000.0
    density_kg_m3: 427.37
    length_m: 0.01
    centres_m:
    - 0.005
piezo:
  length_m: 0.015
  width_m: 0.025
  thickness_m: 0.0005
  compliance_s55_m2_per_n: 4.51e-11
  d15_m_per_v: 5.57e-10
  permittivity_f_per_m: 1.6e-08
  density_kg_m3: 7750.0
  actuator_centre_m: 0.0388
  gap_m: 0.004
stack:
  alumina:
    thickness_m: 0.0005
    shear_modulus_pa: 135200000000.0
    density_kg_m3: 3700.0
    layers: 2
  glue:
    thickness_m: 0.000105
    shear_modulus_pa: 840000000.0
    density_kg_m3: 1410.0
    layers: 4
  actuator_glue_stiffness_factor: 0.1
  sensor_glue_stiffness_factor: 0.005
damping:
  modal_damping_ratios:
  - 0.11
  - 0.02
charge_amplifier:
  feedback_capacitance_f: 2.2e-08
  feedback_resistance_ohm: 2000000.0
mesh:
  elements_per_m: 400.0
  min_elements_per_segment: 2
calibration:
  source_config: beam.yaml
  source_sha256: 88c6b7fd51cf0d8bc759e2aab724921638c628533a782c92e1a317935f824e82
  date_utc: '2026-12-13'
  adopted_not_fitted:
    stack.actuator_glue_stiffness_factor: 0.1
    stack.sensor_glue_stiffness_factor: 0.005
    damping.modal_damping_ratios:
    - 0.11
    - 0.02
  parameters:
    core.foam.shear_modulus_pa:
      initial: 13500000.0
      fitted: 606909.3740978272
      lower: 10000.0
      upper: 100000000.0
  targets_hz:
    1: 29.5
  model_hz:
    1: 29.49999962516925
  relative_residuals:
    1: -1.2706127150430291e-08
  rms_relative_residual: 1.2706127150430291e-08
  success: true
  message: '`gtol` termination condition is satisfied.'
