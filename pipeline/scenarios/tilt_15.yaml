# Initial attitude 15° on roll, pitch and yaw, then regulate to level hover (paper Table 1).
name: tilt_15
duration_s: 5.0
initial_euler_deg: [15, 15, 15]
