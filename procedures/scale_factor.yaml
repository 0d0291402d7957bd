# Scale factor on the rate table (IEEE Std 647; issue 13): plateaus of +-1, 10, 30, 100 and 300 deg/s
# at -40, +20 and +50 degC, each temperature soaked first, with rests (table at 0 deg/s) where the
# bias is read. The sensitive axis stands on the outer axis (R0, ADR 0001), so it sees the whole
# table rate. Segments sf_<rate>_<temperature> and sf_rest*_<temperature> are what
# compensation/scale_factor.py reads; the table keeps turning between plateaus and stops on the move.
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
  - loop:
      over: {temperature: [20, -40, 50]}
      steps:
        - set_temperature: {setpoint_c: "${temperature}", ramp_c_per_min: 2, label: "chamber to ${temperature} degC"}
        - soak: {tolerance_c: 0.3, hold_min: 60, timeout_min: 300, label: "soak at ${temperature} degC"}
        - rate: {dps: 0, duration_min: 2, segment: "sf_rest_${temperature}", label: "rest at ${temperature} degC"}
        - loop:
            over: {dps: [1, -1, 10, -10, 30, -30, 100, -100, 300, -300]}
            steps:
              - rate: {dps: "${dps}", duration_min: 2, segment: "sf_${dps}_${temperature}",
                       label: "${dps} deg/s at ${temperature} degC"}
        - rate: {dps: 0, duration_min: 2, segment: "sf_restend_${temperature}",
                 label: "rest after the plateaus at ${temperature} degC"}
  - move: {orientation: R0, label: table stopped at R0}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 2, label: chamber back to 20 degC}
