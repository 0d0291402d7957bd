# World model of the simulated bench (drivers/sim/world_params.py reads it).
# The values equal the code defaults (tests/test_world.py, test_twin_scatter.py check that); edit
# here to model another unit. Sections chamber, table_outer and table_inner may be added with the
# keys of ChamberParams and AxisParams; left out, their code defaults apply. Site latitude and
# fixture tilt live in bench.yaml (site:): they are what the analysis assumes; table_alignment
# below is the truth the bench does not know.
#
# Sources: PAPER.md (RL-16 drift figures), DESIGN.md (sensor facts). Where the paper gives no number
# (thermal lags, sensor placement), the value is a plausible choice for a ~1 kg glass-ceramic
# monoblock in a metal housing, tuned so that the run-level figures match the paper:
#   uncompensated drift, low-pass filtered (1200 s cutoff period), seed 1:
#     sweep after the 1.5 h warm-up 0.25 deg/h p-p  (PAPER: 0.2 ... 0.3 after design changes)
#     first hours after switch-on    0.52 deg/h p-p  (PAPER: about 0.5 in the first hours)
#   least-squares fits on the sweep: model (4) leaves 0.04 deg/h p-p (PAPER: 0.03 ... 0.05),
#     model (3) 0.47, model (1) 0.56 (PAPER: (1) and (3) leave clearly more).
gyro:
  # --- thermal network (degC, s): lumped nodes behind the chamber air --------------------------
  housing_tau_s: 1200.0            # housing behind air: metal case with chamber fan
  housing_from_block_tau_s: 4800.0 # housing warmed by the block
  block_tau_s: 2400.0              # monoblock mean behind housing (tens of minutes, DESIGN.md)
  block_from_source_tau_s: 9600.0  # block warmed by the discharge hot spot
  source_tau_s: 600.0              # discharge hot spot (anodes/cathode) relaxing into the block
  source_rise_c: 4.0               # hot spot over block, settled: self-heating "a few degC"
  electronics_rise_c: 0.75         # housing over air from the electronics, settled
  convection_c: 1.0                # gradient across the sensors when convection_axis points up
  convection_tau_s: 1200.0         # convection cell settling after a turn (PAPER: dynamic test)
  convection_axis: [0.5, 0.85, 0.15]  # body frame (z = sensitive axis, x = inner table axis)
  # sensor spots: fractions of (hot spot - block) and (housing - block) at T1 and T2 (PAPER exp. 2:
  # sensors at different points of the monoblock; T1 near the discharge, T2 near the mount)
  t1_source_weight: 0.35
  t1_housing_weight: 0.05
  t2_source_weight: 0.05
  t2_housing_weight: 0.15
  t1_tau_s: 30.0                   # sensor lags behind their spots
  t2_tau_s: 90.0
  housing_sensor_tau_s: 20.0
  sensor_noise_c: 0.005            # 1-sigma; DESIGN/brief: noise/resolution 0.01 degC
  sensor_resolution_c: 0.01
  # --- bias law (deg/h): Langmuir gas-flow asymmetry + mean temperature + warm-up ---------------
  bias_offset_dph: 0.05            # null bias at 20 degC, settled
  arm_source_weight: 0.25          # true arm-to-arm temperature difference: what the flow sees;
  arm_housing_weight: 0.08         #   other weights than the sensors' dT, so model (4) is close
  arm_convection_weight: 0.25      #   but not exact
  flow_dph_per_c: 0.06             # per degC of arm difference
  flow_rate_dph_per_c_per_h: 0.02  # per degC/h of its rate (the gradT term of the models)
  viscosity_exponent: 0.7          # He-Ne viscosity ~ T^0.7 scales the flow term (not in the models)
  reference_c: 20.0
  block_dph_per_c: 0.003           # mean block temperature (models see the housing instead)
  block_dph_per_c2: 5.0e-6         # its curvature (not in model (4))
  warmup_fast_dph: 0.3             # cathode / gas clean-up after switch-on (PAPER: ~0.5 deg/h in
  warmup_fast_tau_s: 900.0         #   the first hours); two exponentials, model (4) has one F(t)
  warmup_slow_dph: 0.15
  warmup_slow_tau_s: 1800.0
  # design revision (PAPER.md experiment 3: thermally symmetric discharge-current stabilizer boards,
  # better current balancing, new mirrors cut the uncompensated drift by up to about 3x): a factor on
  # every bias term that moves with temperature or operating time (flow, block, warm-up). 1: the
  # design as modelled above; config/world_sim_revised.yaml sets 1/3.
  design_drift_scale: 1.0
  # --- thermal hysteresis: a rate-independent memory of the block's last direction of travel ----
  # Mirror mounts and bonded joints relax their stress with the temperature travelled, not with
  # time (drivers/sim/gyro_physics.py): after a few widths of travel an up pass reads
  # hysteresis_dph above a down pass at the same temperature, at any ramp rate, after any soak.
  # A few thousandths deg/h, a tenth of the 0.05 deg/h requirement: small, but what up and down
  # sweeps of a real unit show beside the (rate-dependent) gradient terms the models fit.
  hysteresis_dph: 0.004            # up pass minus down pass, same block temperature, deg/h
  hysteresis_width_c: 2.0          # block temperature travel over which the memory turns over, degC
  # --- turn-on to turn-on repeatability (IEEE Std 647), drawn at every switch-on ---------------
  # Each switch-on re-ignites the discharge and re-settles the dither and path-length control, so
  # the null bias and the size of the clean-up transient differ from one switch-on to the next.
  # Navigation-grade RLG data sheets give bias repeatability of a few thousandths deg/h (1-sigma);
  # 0.005 equals the unit's bias instability (DESIGN.md) and is a tenth of the 0.05 deg/h
  # requirement, so the default unit stays a good unit. 10 % of the warm-up amplitude is 0.045
  # deg/h at switch-on but 0.003 deg/h after the one-hour warm-up the procedures wait out.
  turn_on_bias_sigma_dph: 0.005    # offset on the null bias, 1-sigma, deg/h
  turn_on_warmup_sigma: 0.10       # relative scale of both warm-up amplitudes, 1-sigma
  # --- noise and output -------------------------------------------------------------------------
  arw_deg_per_rt_h: 0.003          # DESIGN.md: angle random walk about 0.003 deg/sqrt(h)
  instability_sigma_dph: [0.003, 0.003, 0.003]   # three Gauss-Markov terms: Allan floor about
  instability_tau_s: [100.0, 1000.0, 10000.0]    #   0.0033 deg/h = bias instability 0.005 (DESIGN)
  pulse_weight_arcsec: 1.0         # DESIGN.md: about 1 arcsec (1 pulse/s = 1 deg/h)
  # --- scale factor (IEEE Std 647), ppm of the input; what procedures/scale_factor.yaml measures --
  # Counted angle = true angle x (1 + error). Default 0, the nominal pulse weight exactly, so that the
  # acceptance runs stay what they were to the pulse (15 ppm of the 11.6 deg/h at rest moves the
  # pulse carry, hence some dwell levels by quantization). A navigation-grade RLG as
  # tests/test_scale_factor.py models it: error 15, TC 0.05 per degC, asymmetry 2, nonlinearity 3.
  sf_error_ppm: 0.0                # at reference_c of the block mean
  sf_tc_ppm_per_c: 0.0             # per degC of the block mean
  sf_asymmetry_ppm: 0.0            # scale factor of positive minus negative inputs
  sf_nonlinearity_ppm: 0.0         # cubic: the error grows as (rate / full scale)^2, this at full
  sf_full_scale_dps: 300.0         #   scale; an output term odd in the rate (not an asymmetry)
  lock_time_s: 2.0                 # ignition to laser lock; no samples before
  warmup_flag_s: 600.0             # status bit "warming up" after switch-on
table_alignment:
  # How the two-axis table really stands (drivers/sim/kinematics.py, TableAlignment). The gyro feels
  # the turned geometry; the table's commanded and read-back angles, and the analysis' Omega_0, stay
  # nominal: a misalignment shows in the Earth-rate self-check of the 4+4 dwell means, never in the
  # table's read-backs.
  # Default 0: the default bench is set up perfectly. For scale: a table zero 0.2 deg off north
  # moves E - W by 2 Omega_E cos(lat) sin(55 deg) sin(0.2 deg) = 0.055 deg/h; an outer axis leaning
  # 0.01 deg (a good bubble level) moves the R positions by up to 0.002 deg/h.
  azimuth_offset_deg: 0.0          # the table's zero, clockwise from true north
  outer_tilt_deg: 0.0              # the outer axis off the local vertical
  outer_tilt_toward_deg: 0.0       # azimuth its top leans toward, clockwise from north
