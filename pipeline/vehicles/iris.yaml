# The vehicle the default study flies: the 3DR Iris of PX4's Gazebo model
# (Tools/simulation/gazebo models/iris/iris.sdf). Format: impc/sim/vehicle_file.py.
# The numbers are written to the last digit: they are exactly impc.dynamics.vehicle's Iris.
name: iris
description: >-
  PX4 Gazebo iris.sdf: 1.5 kg, J = diag(0.029125, 0.029125, 0.055225) kg m^2, rotor hubs at
  (+-0.13, +-0.22) m, motor constant 5.84e-6 N/(rad/s)^2 at 1100 rad/s (7.0664 N per rotor),
  moment constant 0.06 m. No motor lag and no control delay (the paper's simulator has
  neither); RotorPy flies it with the sdf's 0.0125 s motor time constant (docs/ROTORPY.md).
airframe:
  mass_kg: 1.5
  inertia_kgm2:
    - [0.029125, 0.0, 0.0]
    - [0.0, 0.029125, 0.0]
    - [0.0, 0.0, 0.055225]
  arm_length_m: 0.25553864678361277    # hypot(0.13, 0.22)
  arm_angle_rad: 1.0370881351556351    # atan2(0.22, 0.13): front rotors from body x
  rotor_thrust_min_n: 0.0
  rotor_thrust_max_n: 7.0664           # 5.84e-6 x 1100^2
  yaw_moment_coeff_m: 0.06
  motor_time_constant_s: 0.0           # first-order lag of each rotor's thrust, s
  control_delay_s: 0.0                 # command to rotors, s (a multiple of the 1 ms physics step)
imu:
  preset: epson_g365                   # the Epson M-G365PDC1 the paper cites (ImuNoiseParams defaults)
