procedure:
  name: rate_above_limit
  version: "0.1"
steps:
  - move: {orientation: R0}
  - rate: {dps: 400, duration_min: 2, segment: sf_400_20}
