# The default simulated bench plus a temperature logger on the unit (the paper's experiment 2,
# procedures/sensor_placement.yaml), here a SCPI data-acquisition unit (DAQ970A / 34970A style, a
# 20-channel multiplexer card in slot 1) reached through VISA, each channel named and placed.
# On the twin, channel 1nn reads spot nn-1 of the world's logger section (drivers/sim/logger_spots.py),
# the same spots config/bench_logger.yaml's Modbus module reads on input nn-1.
station: sim-bench-daq
speed: 1000                # clock acceleration on the simulated bench; real instruments force 1
site:
  latitude_deg: 50.45      # deg north (Kyiv); sets the Earth-rate projection
  fixture_tilt_deg: 55.0   # sensitive axis tilt in the fixture, deg from the mount normal
  # standard uncertainties (type B) for every verdict's budget: take them from your site survey,
  # fixture drawing and table alignment record
  latitude_u_deg: 0.005    # deg (about 500 m)
  fixture_tilt_u_deg: 0.02 # deg (machined fixture)
  table_azimuth_u_deg: 0.02   # deg (table zero surveyed to north)
  temperature_u_c: 0.1     # degC, each gyro temperature sensor
simulator:
  world: world_sim_placement.yaml   # world_sim.yaml plus the anode current imbalance (experiment 2)
  seed: 42
  gyro_serial: RL16-0042
  sample_rate_hz: 10       # gyro samples per bench second (a real RL-16 interface runs 2 kHz)
chamber:
  profile: watlow_f4t
  min_setpoint_c: -55
  max_setpoint_c: 85
  max_ramp_c_per_min: 3
table: {}
gyro: {}
logger:
  kind: scpi_daq           # the other kind is the Modbus module (config/bench_logger.yaml)
  resource: "TCPIP::127.0.0.1::15024::SOCKET"   # VISA resource; on a LAN DAQ typically port 5025
  visa_library: "@py"      # pyvisa-py; "" for an installed NI-VISA or Keysight VISA
  timeout_s: 2.0           # wall s per exchange (a scan of 8 thermocouples takes well under 1 s)
  channels:                # position_mm: on the unit's drawing, x right and y up from the block centre
    - {name: anode, input: 101, location: discharge anode region, sensor: thermocouple_t, position_mm: [0, 45]}
    - {name: cathode, input: 102, location: "cathode, far side of the cell", sensor: thermocouple_t, position_mm: [0, -45]}
    - {name: mirror_1, input: 103, location: mirror block 1 (readout corner), sensor: thermocouple_t, position_mm: [-60, 35]}
    - {name: mirror_2, input: 104, location: mirror block 2 (path-length control), sensor: thermocouple_t, position_mm: [60, 35]}
    - {name: mirror_3, input: 105, location: mirror block 3, sensor: thermocouple_t, position_mm: [0, -70]}
    - {name: block_centre, input: 106, location: middle of the monoblock, sensor: pt100, position_mm: [0, 0]}
    - {name: mount, input: 107, location: mount flange, sensor: thermocouple_t, position_mm: [-85, -60]}
    - {name: housing_top, input: 108, location: "outside of the case, top", sensor: thermocouple_t, position_mm: [0, 95]}
holds:
  chamber_band_c: 2.0
  settle_s: 120
  disk_min_mb: 200
  timeout_min: 60
  link_timeout_s: 120       # wall s an instrument link may stay down (the run holds) before it is a fault
safe_state:
  chamber_setpoint_c: 20.0
  ramp_c_per_min: 1.0
poll_interval_s: 1.0
runs_dir: ../runs              # relative to this file: the station folder's runs/
