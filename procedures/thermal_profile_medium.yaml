# Thermal profile for the thermal model (issue 13), 0.5 degC/min, hot switch-on: the gyro is
# switched on at +50 degC after an unpowered hot soak, then ramps down and up over +50...-40 degC,
# passing +5 degC once downward and once upward with a settled plateau each (the bias hysteresis),
# table at N throughout. One of three profiles (with thermal_profile_slow and thermal_profile_fast).
# About 20 h at 1x. Validate with: bench validate procedures/thermal_profile_medium.yaml
procedure:
  name: thermal_profile_medium
  version: "1.0"
  description: >
    Hot switch-on at +50 degC, ramps at 0.5 degC/min to -40 and back to +50 degC, settled
    plateaus at +5 degC reached from above and from below; table at N throughout.
  unit_type: RL-16
  characterization: [thermal_model]
steps:
  - power_gyro: {power: off, label: gyro off (a hot switch-on)}
  - move: {orientation: N, label: table to N}
  - set_temperature: {setpoint_c: 50, ramp_c_per_min: 2, label: chamber to +50 degC}
  - soak: {tolerance_c: 0.5, hold_min: 120, timeout_min: 180, label: hot soak unpowered}
  - power_gyro: {power: on, label: gyro switch-on at +50 degC}
  - record: {duration_min: 60, segment: warmup, label: self-heating at +50 degC}
  - set_temperature: {setpoint_c: 5, ramp_c_per_min: 0.5, label: cool to +5 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 180, segment: ramp_down_+5, label: ramp down}
  - soak: {tolerance_c: 0.5, hold_min: 120, timeout_min: 180, label: settle at +5 degC}
  - record: {duration_min: 120, segment: plateau_down_+5, label: plateau at +5 degC from above}
  - set_temperature: {setpoint_c: -40, ramp_c_per_min: 0.5, label: cool to -40 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 180, segment: ramp_down_-40, label: ramp down}
  - record: {duration_min: 60, segment: plateau_-40, label: plateau at -40 degC}
  - set_temperature: {setpoint_c: 5, ramp_c_per_min: 0.5, label: heat to +5 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 180, segment: ramp_up_+5, label: ramp up}
  - soak: {tolerance_c: 0.5, hold_min: 120, timeout_min: 180, label: settle at +5 degC}
  - record: {duration_min: 120, segment: plateau_up_+5, label: plateau at +5 degC from below}
  - set_temperature: {setpoint_c: 50, ramp_c_per_min: 0.5, label: heat to +50 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 180, segment: ramp_up_+50, label: ramp up}
  - record: {duration_min: 60, segment: plateau_+50, label: plateau at +50 degC}
