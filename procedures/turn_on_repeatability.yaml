# Turn-on to turn-on repeatability (IEEE Std 647): three power cycles at +20, -40 and +50 degC. Each
# cycle: gyro off for 3 h, so the unit cools to the chamber (its slowest thermal lag is about 1 h:
# 5 % of the self-heating is left), switch-on, a 4 h warm-up, then 1 h of settled bias. A new chamber
# temperature first gets 3 h more with the gyro off (after a 60 degC change, 3 h leave 3 degC to go,
# 6 h 0.2 degC), so its first switch-on starts from equilibrium like the others. Table at N.
# The same data gives the warm-up time per temperature and, from the settled biases at three
# temperatures, the bias temperature sensitivity. About 85 h at 1x (bench validate).
procedure:
  name: turn_on_repeatability
  version: "1.0"
  description: >
    Three switch-ons at each of +20, -40 and +50 degC, each after 3 h off: 4 h warm-up, 1 h settled
    bias; table at N throughout.
  unit_type: RL-16
  characterization: [repeatability, warmup, bias_temperature]
steps:
  - power_gyro: {power: off, label: gyro off}
  - move: {orientation: N, label: table to N}
  - set_temperature: {setpoint_c: 20, ramp_c_per_min: 3, label: chamber to +20 degC}
  - soak: {tolerance_c: 0.5, hold_min: 180, timeout_min: 300, label: "gyro off: the unit settles to +20 degC"}
  - loop:
      over: {n: [1, 2, 3]}
      steps:
        - power_gyro: {power: off, label: gyro off to cool}
        - soak: {tolerance_c: 0.5, hold_min: 180, timeout_min: 300, label: off at +20 degC}
        - power_gyro: {power: on, label: "switch-on ${n} at +20 degC"}
        - record: {duration_min: 240, segment: "warmup_+20_${n}", label: warm-up}
        - record: {duration_min: 60, segment: "settled_+20_${n}", label: settled bias}
  - power_gyro: {power: off, label: gyro off for the change of temperature}
  - set_temperature: {setpoint_c: -40, ramp_c_per_min: 3, label: chamber to -40 degC}
  - soak: {tolerance_c: 0.5, hold_min: 180, timeout_min: 300, label: "gyro off: the unit settles to -40 degC"}
  - loop:
      over: {n: [1, 2, 3]}
      steps:
        - power_gyro: {power: off, label: gyro off to cool}
        - soak: {tolerance_c: 0.5, hold_min: 180, timeout_min: 300, label: off at -40 degC}
        - power_gyro: {power: on, label: "switch-on ${n} at -40 degC"}
        - record: {duration_min: 240, segment: "warmup_-40_${n}", label: warm-up}
        - record: {duration_min: 60, segment: "settled_-40_${n}", label: settled bias}
  - power_gyro: {power: off, label: gyro off for the change of temperature}
  - set_temperature: {setpoint_c: 50, ramp_c_per_min: 3, label: chamber to +50 degC}
  - soak: {tolerance_c: 0.5, hold_min: 180, timeout_min: 300, label: "gyro off: the unit settles to +50 degC"}
  - loop:
      over: {n: [1, 2, 3]}
      steps:
        - power_gyro: {power: off, label: gyro off to cool}
        - soak: {tolerance_c: 0.5, hold_min: 180, timeout_min: 300, label: off at +50 degC}
        - power_gyro: {power: on, label: "switch-on ${n} at +50 degC"}
        - record: {duration_min: 240, segment: "warmup_+50_${n}", label: warm-up}
        - record: {duration_min: 60, segment: "settled_+50_${n}", label: settled bias}
