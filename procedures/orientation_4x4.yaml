# Dynamic test (PAPER.md, experiment 4): at a fixed 20 degC, four azimuth positions N, E, S, W with
# the sensitive axis up (tilted 55 deg in its fixture), then four positions about the sensitive axis
# with the axis turned perpendicular to the azimuth positions. One continuous recording; every
# orientation change is an event (the vertical lines of the paper's Fig. 5).
procedure:
  name: orientation_4x4
  version: "1.0"
  description: 4+4 orientation sequence at +20 degC, 30 min per position.
  unit_type: RL-16
  acceptance: [orientation]
  characterization: [noise]      # the dwells: Allan noise terms, in-run bias stability
steps:
  - power_gyro: {power: off, label: gyro off (a separate switch-on)}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 2, label: chamber to 20 degC}
  - soak: {tolerance_c: 0.3, hold_min: 15, timeout_min: 120, label: settle at 20 degC}
  - move: {orientation: N, label: table to N}
  - power_gyro: {power: on, label: gyro switch-on}
  - record: {duration_min: 30, segment: warmup, label: warm-up before the sequence}
  - loop:
      over: {position: [N, E, S, W, R0, R90, R180, R270]}
      steps:
        - move: {orientation: "${position}", label: "table to ${position}"}
        - record: {duration_min: 30, segment: "${position}", label: "dwell at ${position}"}
