"""A twin of the user's vehicle from a log with PX4 setpoints (issue 15): identification.

:mod:`.config` (the knobs), :mod:`.geometry` (PX4's normalised allocation, torque per unit
command), :mod:`.fit` (gains jointly with control delay and motor lag, bootstrap CIs),
:mod:`.identify` (checks, the twin vehicle file and the report).
"""
