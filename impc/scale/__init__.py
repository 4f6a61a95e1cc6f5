"""Scale-out: fly shards of a stage's flights in this process or on a Ray cluster.

:mod:`impc.scale.config` (the typed ``executor`` settings), :mod:`impc.scale.shards` (the
deterministic cut of a flight list into shards), :mod:`impc.scale.executor` (the
:class:`~impc.scale.executor.Executor` seam and the in-process executor) and
:mod:`impc.scale.ray_executor` (the only module that imports Ray) — docs/SCALE.md.
"""
