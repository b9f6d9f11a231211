# JPL Sample Return Rover (thesis §2.6, Appendices A and B). Lengths in m, masses in kg,
# angles in deg, weights of eq 12 dimensionless (stability) or per rad² (clearance).
# Total weight 115.27 N (Appendix B), the arm 2.25 kg of it (§2.1).
gravity: 9.81
wheel_radius: 0.1008
half_width: 0.2119
upper_link: 0.2544
lower_link: 0.1555
lower_link_tilt_deg: 7.735      # theta_10 = 0.135 rad
shoulder_nominal_deg: 67.5
shoulder_range_deg: 45.0
differential_limit_deg: 35.0
body_mass: 6.0
body_com: [-0.0385, -0.0005]    # fitted so the level nominal CoM matches Appendix B's constants
upper_link_mass: 0.22
wheel_mass: 0.655
body_half_length: 0.20
body_half_width: 0.15
body_bottom: -0.06
arm_mount: [0.12, 0.06]
arm_upper_length: 0.1961         # Appendix B's upper-arm moment 0.02796 of the total mass
arm_fore_length: 0.3128          # Appendix B's forearm moment 0.01464 of the total mass
arm_upper_mass: 1.15
arm_fore_mass: 1.10
arm_shoulder_offset_deg: 12.1467  # Appendix B's 0.212 rad
arm_nominal_deg: [0.0, 90.0, 90.0]          # Appendix B's eta: yaw, shoulder, elbow
arm_lower_deg: [-180.0, 12.1467, 0.0]       # upper arm horizontal; forearm 90 deg down
arm_upper_deg: [180.0, 102.1467, 180.0]     # upper arm vertical; forearm 90 deg up
stability_weights: [1.0, 1.0, 1.0, 1.0]
shoulder_weight: 10.0
arm_weight: 1.0
