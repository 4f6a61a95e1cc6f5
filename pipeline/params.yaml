# The pipeline's configuration: one section per stage plus `paths`, the only place paths
# are written. Stages read their section with unknown keys rejected; `--set key=value`
# overrides a value for one run.
paths:
  scenarios_dir: pipeline/scenarios
  sources_file: pipeline/sources.yaml
  sim_dir: datasets/sim
  real_dir: datasets/real
  models_dir: datasets/models
  reports_dir: datasets/reports

ingest:
  only: []            # source names; empty: every source in sources.yaml
  quality:
    gap_factor: 2.5       # a gap is a time step > gap_factor x the median step
    rate_window_s: 1.0    # window over which the sample rate is estimated, s
    rate_tolerance: 0.2   # relative change of the windowed rate flagged as a rate change
