# Thermal profile for the thermal model (issue 13), 1 degC/min, switch-on at +20 degC: down to
# -40, up to +50 and back over -40...+50 degC, passing +5 degC once upward and once downward with a
# settled plateau each (the bias hysteresis), table at N throughout. One of three profiles (with
# thermal_profile_slow and thermal_profile_medium). About 15 h at 1x.
# Validate with: bench validate procedures/thermal_profile_fast.yaml
procedure:
  name: thermal_profile_fast
  version: "1.0"
  description: >
    Switch-on at +20 degC, ramps at 1 degC/min to -40, +50 and back to +20 degC, settled plateaus
    at +5 degC reached from below and from above; table at N throughout.
  unit_type: RL-16
  characterization: [thermal_model]
steps:
  - power_gyro: {power: off, label: gyro off (a separate switch-on)}
  - move: {orientation: N, label: table to N}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 2, label: chamber to +20 degC}
  - soak: {tolerance_c: 0.5, hold_min: 30, timeout_min: 120, label: settle at +20 degC}
  - power_gyro: {power: on, label: gyro switch-on at +20 degC}
  - record: {duration_min: 60, segment: warmup_+20, label: self-heating at +20 degC}
  - set_temperature: {setpoint_c: -40, ramp_c_per_min: 1, label: cool to -40 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 120, segment: ramp_down_-40, label: ramp down}
  - record: {duration_min: 60, segment: plateau_-40, label: plateau at -40 degC}
  - set_temperature: {setpoint_c: 5, ramp_c_per_min: 1, label: heat to +5 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 120, segment: ramp_up_+5, label: ramp up}
  - soak: {tolerance_c: 0.5, hold_min: 120, timeout_min: 180, label: settle at +5 degC}
  - record: {duration_min: 120, segment: plateau_up_+5, label: plateau at +5 degC from below}
  - set_temperature: {setpoint_c: 50, ramp_c_per_min: 1, label: heat to +50 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 120, segment: ramp_up_+50, label: ramp up}
  - record: {duration_min: 60, segment: plateau_+50, label: plateau at +50 degC}
  - set_temperature: {setpoint_c: 5, ramp_c_per_min: 1, label: cool to +5 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 120, segment: ramp_down_+5, label: ramp down}
  - soak: {tolerance_c: 0.5, hold_min: 120, timeout_min: 180, label: settle at +5 degC}
  - record: {duration_min: 120, segment: plateau_down_+5, label: plateau at +5 degC from above}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 1, label: return to +20 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 60, segment: return_+20, label: return}
  - record: {duration_min: 30, segment: plateau_+20, label: final plateau at +20 degC}
