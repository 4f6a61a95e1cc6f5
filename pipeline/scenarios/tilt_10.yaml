# Initial attitude 10° on roll, pitch and yaw, then regulate to level hover (paper Table 1).
name: tilt_10
duration_s: 5.0
initial_euler_deg: [10, 10, 10]
