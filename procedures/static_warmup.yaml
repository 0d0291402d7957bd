# Static run at a fixed 20 degC (PAPER.md, experiment 2): switch-on and record the self-heating.
procedure:
  name: static_warmup
  version: "1.0"
  description: Switch-on at +20 degC, six hours of self-heating, table at N.
  unit_type: RL-16
  acceptance: [warmup]
  characterization: [warmup]
steps:
  - move: {orientation: N, label: table to N}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 2, label: chamber to 20 degC}
  - soak: {tolerance_c: 0.3, hold_min: 30, timeout_min: 180, label: settle at 20 degC}
  - power_gyro: {power: on, label: gyro switch-on}
  - record: {duration_min: 360, segment: warmup_+20, label: self-heating at +20 degC}
