# The thesis's passenger vehicle (Table 1, §3.4). SI units: kg, m, N/m, N s/m, N m, deg.
gravity: 9.81
body_mass: 534.0
body_length: 4.0          # box for the inertia and for body-terrain contact
body_height: 0.8
wheel_mass: 36.6
wheel_radius: 0.5
wheelbase: 3.0
mount_height: -0.3        # suspension mounts below the body's CoM (L_iy), m
suspension_length: 0.54   # unloaded mount-to-wheel-centre length, m
suspension_k_x: 1870000.0    # along body x
suspension_k_y: 18700.0    # along body y
suspension_c: 1398.0
tire_k: 184000.0
tire_c: 1398.0
mu: 0.7
bearing_damping: 5.0      # N m s/rad (§3.4)
max_torque: 600.0         # per wheel: climbs 20 deg from rest; steeper than 23.8 deg needs a run-up
max_pitch_deg: 45.0
