# `bench nightly --config config/nightly_datasheet.yaml`: the calibration night plus the data sheet's
# characterization runs (IEEE Std 647: scale factor on the rate table, turn-on repeatability, warm-up
# and bias temperature sensitivity), for a unit's acceptance or a weekend: about 118 h at 1x (the
# nightly's 22 h, scale factor 11 h, repeatability 85 h). Everything else as config/nightly.yaml; the
# report's data sheet comes from the characterization runs, its verdict from the verification runs.
bench_config: bench.yaml
unit:                          # empty: calibrate the unit whose serial the gyro reports
calibration:                   # run first, fitted together (about 12 h at 1x)
  - ../procedures/nightly_calibration.yaml
verification:                  # then, each from its own switch-on: judged, never fitted (about 10 h at 1x)
  - ../procedures/short_sweep.yaml
  - ../procedures/orientation_4x4.yaml
characterization:              # last, each from its own switch-on: the data sheet's, never fitted nor judged
  - ../procedures/scale_factor.yaml           # about 11 h at 1x
  - ../procedures/turn_on_repeatability.yaml  # about 85 h at 1x
duration_scale: 1.0            # <1 shortens record/soak-hold steps (dry runs only)
results_dir: ../nightly        # status.json, morning-summary.txt, <unit>/calibration.json, <unit>/<night>/
runs_dir:                      # empty: the bench config's runs_dir
operator: nightly job (unattended)
live_port:                     # e.g. 8765: stream each run for Foxglove / Lichtblick (ws://127.0.0.1:8765)
fit:
  model: "4"                   # the paper's final model: K1 dT + K2 dT' + K3 dT^2 + K4 T_K + K5 F(t)
  omega0: given                # Omega_0 from the table angles and the site latitude
  lowpass_cutoff_period_s: 1800   # s, one 4+4 dwell
history:
  database: ../nightly/history.sqlite
  coefficient_rel: 0.2         # flag a coefficient that moved by more than 20 % of its previous value ...
  coefficient_sigma: 3.0       # ... and by more than 3 combined standard errors
  drift_dph: 0.01              # flag a raw or compensated drift that moved by more than 0.01 deg/h
