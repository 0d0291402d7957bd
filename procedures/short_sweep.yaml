# A verification sweep: the -40...+50 degC range at 3 degC/min with 30 min plateaus, from its own
# switch-on (the gyro is switched off first), so a calibration is judged on a run it was not fitted
# on (DESIGN.md, acceptance). About 4 h at 1x.
procedure:
  name: short_sweep
  version: "1.0"
  description: >
    Verification sweep after a separate switch-on: 20 -> -40 -> +50 -> 20 degC at 3 degC/min,
    30 min plateaus; table at N throughout.
  unit_type: RL-16
  acceptance: [sweep]
steps:
  - power_gyro: {power: off, label: gyro off (a separate switch-on)}
  - move: {orientation: N, label: table to N}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 2, label: chamber to 20 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 120, label: settle at 20 degC}
  - power_gyro: {power: on, label: gyro switch-on}
  - record: {duration_min: 60, segment: warmup_+20, label: self-heating at +20 degC}
  - set_temperature: {setpoint_c: -40, ramp_c_per_min: 3, label: cool to -40 degC}
  - soak: {tolerance_c: 0.5, hold_min: 5, timeout_min: 120, segment: ramp_down_-40, label: ramp down}
  - record: {duration_min: 30, segment: plateau_-40, label: plateau at -40 degC}
  - set_temperature: {setpoint_c: 50, ramp_c_per_min: 3, label: heat to +50 degC}
  - soak: {tolerance_c: 0.5, hold_min: 5, timeout_min: 150, segment: ramp_up_+50, label: ramp up}
  - record: {duration_min: 30, segment: plateau_+50, label: plateau at +50 degC}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 3, label: return to 20 degC}
  - soak: {tolerance_c: 0.5, hold_min: 5, timeout_min: 120, segment: return_+20, label: return}
  - record: {duration_min: 30, segment: plateau_+20, label: final plateau at +20 degC}
