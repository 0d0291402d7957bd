# Thermal sweep -40 ... +50 degC (PAPER.md, experiment 1): one continuous recording,
# segments tagged by warm-up, ramp and plateau. Validate with: bench validate procedures/thermal_sweep.yaml
procedure:
  name: thermal_sweep
  version: "1.0"
  description: >
    Switch-on at 20 degC, cool to -40 degC, soak, heat to +50 degC, soak, return to 20 degC.
    Table at N (sensitive axis 55 deg from vertical toward north) throughout.
  unit_type: RL-16
  acceptance: [sweep]
steps:
  - move: {orientation: N, label: table to N}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 2, label: chamber to 20 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 120, label: settle at 20 degC}
  - power_gyro: {power: on, label: gyro switch-on}
  - record: {duration_min: 60, segment: warmup_+20, label: self-heating at +20 degC}
  - set_temperature: {setpoint_c: -40, ramp_c_per_min: 1, label: cool to -40 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 180, segment: ramp_down_-40, label: ramp down}
  - record: {duration_min: 120, segment: plateau_-40, label: plateau at -40 degC}
  - set_temperature: {setpoint_c: 50, ramp_c_per_min: 1, label: heat to +50 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 240, segment: ramp_up_+50, label: ramp up}
  - record: {duration_min: 120, segment: plateau_+50, label: plateau at +50 degC}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 1, label: return to 20 degC}
  - soak: {tolerance_c: 0.5, hold_min: 10, timeout_min: 120, segment: return_+20, label: return}
  - record: {duration_min: 30, segment: plateau_+20, label: final plateau at +20 degC}
