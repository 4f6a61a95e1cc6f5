"""IMU measurement and noise model (Epson M-G365PDC1 class) and Allan-deviation analysis.

Modules: :mod:`~impc.sensors.noise` (noise parameters, no torch), :mod:`~impc.sensors.imu`
(the batched torch measurement model), :mod:`~impc.sensors.allan` (Allan deviation).
"""
