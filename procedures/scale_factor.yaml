# Scale factor on the rate table (IEEE Std 647; issue 13): plateaus of +-1, 10, 30, 100 and 300 deg/s
# at +20, -40 and +50 degC, each temperature soaked 2 h after the air settles (the
# block follows the air with tens of minutes' lags: 90 % of the way after 2 h; the analysis takes each
# plateau's own block temperature), with rests (table at 0 deg/s) before and after the plateaus,
# where the bias and its drift are read. The sensitive axis stands on the outer axis (R0, ADR 0001),
# so it sees the whole table rate. Segments sf_<rate>_<temperature> and
# sf_rest*_<temperature> are what compensation/scale_factor.py reads; the table keeps turning from
# one plateau to the next and stops on the final move. Written out, not looped: the editor schema
# takes numbers only where numbers go.
procedure:
  name: scale_factor
  version: "1.0"
  description: Scale factor, its temperature coefficient, nonlinearity and asymmetry on the rate table.
  unit_type: RL-16
  characterization: [scale_factor]
steps:
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 2, label: chamber to 20 degC}
  - soak: {tolerance_c: 0.3, hold_min: 15, timeout_min: 120, label: settle at 20 degC}
  - move: {orientation: R0, label: sensitive axis on the outer axis}
  - power_gyro: {power: on, label: gyro switch-on}
  - record: {duration_min: 60, label: warm-up}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 2, label: chamber to +20 degC}
  - soak: {tolerance_c: 0.3, hold_min: 120, timeout_min: 300, label: soak at +20 degC}
  - rate: {dps: 0, duration_min: 2, segment: sf_rest_+20}
  - rate: {dps: 1, duration_min: 2, segment: sf_+1_+20}
  - rate: {dps: -1, duration_min: 2, segment: sf_-1_+20}
  - rate: {dps: 10, duration_min: 2, segment: sf_+10_+20}
  - rate: {dps: -10, duration_min: 2, segment: sf_-10_+20}
  - rate: {dps: 30, duration_min: 2, segment: sf_+30_+20}
  - rate: {dps: -30, duration_min: 2, segment: sf_-30_+20}
  - rate: {dps: 100, duration_min: 2, segment: sf_+100_+20}
  - rate: {dps: -100, duration_min: 2, segment: sf_-100_+20}
  - rate: {dps: 300, duration_min: 2, segment: sf_+300_+20}
  - rate: {dps: -300, duration_min: 2, segment: sf_-300_+20}
  - rate: {dps: 0, duration_min: 2, segment: sf_restend_+20}
  - set_temperature: {setpoint_c: -40, ramp_c_per_min: 2, label: chamber to -40 degC}
  - soak: {tolerance_c: 0.3, hold_min: 120, timeout_min: 300, label: soak at -40 degC}
  - rate: {dps: 0, duration_min: 2, segment: sf_rest_-40}
  - rate: {dps: 1, duration_min: 2, segment: sf_+1_-40}
  - rate: {dps: -1, duration_min: 2, segment: sf_-1_-40}
  - rate: {dps: 10, duration_min: 2, segment: sf_+10_-40}
  - rate: {dps: -10, duration_min: 2, segment: sf_-10_-40}
  - rate: {dps: 30, duration_min: 2, segment: sf_+30_-40}
  - rate: {dps: -30, duration_min: 2, segment: sf_-30_-40}
  - rate: {dps: 100, duration_min: 2, segment: sf_+100_-40}
  - rate: {dps: -100, duration_min: 2, segment: sf_-100_-40}
  - rate: {dps: 300, duration_min: 2, segment: sf_+300_-40}
  - rate: {dps: -300, duration_min: 2, segment: sf_-300_-40}
  - rate: {dps: 0, duration_min: 2, segment: sf_restend_-40}
  - set_temperature: {setpoint_c: 50, ramp_c_per_min: 2, label: chamber to +50 degC}
  - soak: {tolerance_c: 0.3, hold_min: 120, timeout_min: 300, label: soak at +50 degC}
  - rate: {dps: 0, duration_min: 2, segment: sf_rest_+50}
  - rate: {dps: 1, duration_min: 2, segment: sf_+1_+50}
  - rate: {dps: -1, duration_min: 2, segment: sf_-1_+50}
  - rate: {dps: 10, duration_min: 2, segment: sf_+10_+50}
  - rate: {dps: -10, duration_min: 2, segment: sf_-10_+50}
  - rate: {dps: 30, duration_min: 2, segment: sf_+30_+50}
  - rate: {dps: -30, duration_min: 2, segment: sf_-30_+50}
  - rate: {dps: 100, duration_min: 2, segment: sf_+100_+50}
  - rate: {dps: -100, duration_min: 2, segment: sf_-100_+50}
  - rate: {dps: 300, duration_min: 2, segment: sf_+300_+50}
  - rate: {dps: -300, duration_min: 2, segment: sf_-300_+50}
  - rate: {dps: 0, duration_min: 2, segment: sf_restend_+50}
  - move: {orientation: R0, label: table stopped at R0}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 2, label: chamber back to 20 degC}
