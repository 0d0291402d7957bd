# Default bench: the simulated bench (digital twin) embedded in-process on loopback.
# The same file shape drives real instruments: remove `simulator`, set the addresses
# (see config/bench_loopback.yaml for a bench reached over its links).
station: sim-bench-1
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
  world: world_sim.yaml    # world-model parameters (thermal lags, bias law, noise)
  seed: 42
  gyro_serial: RL16-0042
  sample_rate_hz: 10       # gyro samples per bench second (a real RL-16 interface runs 2 kHz)
chamber:
  profile: watlow_f4t
  min_setpoint_c: -55
  max_setpoint_c: 85
  max_ramp_c_per_min: 3
table:
  max_rate_dps: 300        # deg/s, the scale factor plateaus (procedures/scale_factor.yaml); moves
                           # without a rate go at the controller's move rate (20 deg/s on the twin)
gyro: {}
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
