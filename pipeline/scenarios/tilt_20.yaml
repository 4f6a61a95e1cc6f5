# Initial attitude 20° on roll, pitch and yaw, then regulate to level hover (paper Table 1).
name: tilt_20
duration_s: 5.0
initial_euler_deg: [20, 20, 20]
