# Named SRR terrain scenarios (envs/srr/terrain.py builds them). Lengths in m, angles in deg.
flat:
  length: 10.0
hillside:            # Fig 9: a hillside that steepens to its worst and eases off again
  length: 10.0
  ramp_start: 0.3
  peak_start: 2.5
  peak_end: 7.5
  ramp_end: 9.7
  max_cross_slope_deg: 28.0
  bump_height: 0.02
  bump_wavelength: 1.3
ditch_hill:          # Fig 11: a ditch across the path, then a hill, on a gentle cross-slope
  length: 10.0
  ditch_x: 3.0
  ditch_depth: 0.22
  ditch_sigma: 0.22
  hill_x: 7.0
  hill_height: 0.22
  hill_sigma: 0.22
  cross_slope_deg: 12.0
forward_descent:     # Fig 19: a descent steepening past the fixed rover's tipover angle
  length: 10.0
  start: 1.0
  full: 8.0
  max_slope_deg: 44.0
