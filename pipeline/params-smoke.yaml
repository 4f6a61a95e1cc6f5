# Smoke-test parameters: the same graph as params.yaml on a tiny budget (CI runs it).
# Use: cp pipeline/params-smoke.yaml pipeline/params.yaml in a scratch copy, then dvc repro.
paths: {scenarios_dir: pipeline/scenarios, vehicle_file: pipeline/vehicles/iris.yaml,
  sources_file: pipeline/sources.yaml,
  samples_dir: datasets/samples, sim_dir: datasets/sim,
  real_dir: datasets/real, models_dir: datasets/models, reports_dir: datasets/reports,
  rotorpy_dir: datasets/rotorpy, twin_dir: datasets/twin}
executor: {kind: local, address: auto, num_cpus: 1, embedded_cpus: null, connect_timeout_s: 30,
  max_retries: 3, max_pending: 64}
ingest:
  only: []
  quality: {gap_factor: 2.5, rate_window_s: 1.0, rate_tolerance: 0.2}
generate:
  seed: 2025
  batch_size: 64
  controller: {mass_factor: 1.5, inertia_factor: 1.5, horizon: 10, dt_s: 0.02}
  noise: {control_noise_std: 0.0001, attitude_noise_std_rad_s2: 0.0873, imu_unit_seed: 0,
    noise_free: false}
  train:
    scenarios: [hover, tilt_10, tilt_20, step_10]
    flights_per_scenario: 1
  test:
    scenarios: [tilt_20]
    flights_per_scenario: 1
train:
  data_dir: null
  trainer:
    variant: mpc_plus
    objective: replay
    seed: 0
    iterations: 30
    steps_per_batch: 0
    lr_params: 0.05
    lr_network: 0.001
    supervised_weight: 1.0
    impc_coupling: decoupled
    consistency_weight: 0.0
    consistency_start: 0.5
    initial_mass_factor: 1.5
    initial_inertia_factor: 1.5
    learn_off_diagonal: true
    checkpoint_every: 10
    mpc_horizon: 20
    loss: {attitude_weight: 1.0e4, rate_weight: 1.0e3, velocity_weight: 1.0e3, position_weight: 0.0,
      robust: cauchy, huber_delta: 2.0, supervised_robust: squared}
    denoiser: {window: 10, encoder_width: 64, decoder_width: 64, gyro_scale_rad_s: 0.01,
      accel_scale_m_s2: 0.1, covariance_head: false}
train_rounds:
  rounds: {rounds: 3, iterations_per_round: 1, scenarios: [tilt_20], flights_per_scenario: 1, seed: 11}
  trainer: {variant: mpc_plus, objective: bilevel, bilevel_gradient: first_order, seed: 0,
    lr_params: 0.05, initial_mass_factor: 1.5, initial_inertia_factor: 1.5, mpc_horizon: 10}

train_real:
  sources: [px4_real_flight_stabilized, px4_sitl_mission_groundtruth]
  attitude_sources: [px4_sitl_mission_groundtruth]
  effectiveness: {holdout_fraction: 0.2, delay_steps: 0, thrust_offset: false}
  replay: {iterations: 3, pairs_per_batch: 256, denoiser: {encoder_width: 16, decoder_width: 16}}
  attitude: {iterations: 3, denoiser: {encoder_width: 16, decoder_width: 16}}
train_twin:
  sources:
    px4_real_flight_stabilized: {mass_kg: null}
    px4_sitl_mission_groundtruth: {mass_kg: 1.5, geometry_file: pipeline/vehicles/iris.yaml}
  fit: {coarse_points: 5, bootstrap: {replicates: 2}}
eval_twin:
  seed: 4242
  seeds_per_cell: 1
  nominal_file: pipeline/vehicles/iris.yaml
  initial_cells: [tilt_20]
  impulse_cells: []
  step_cells: []
train_ppo:
  total_timesteps: 4800
  n_envs: 16
  seed: 0
  env: {max_wind_m_s: 10.0, max_initial_deg: 20.0}
eval:
  seed: 4242
  seeds_per_cell: 2
  variants: [imu_mpc, imu_plus_mpc, imu_mpc_plus, impc, ppo, imu_start_mpc, imu_plus_start_mpc]
  mass_factor: 1.5
  inertia_factor: 1.5
  initial_cells: [tilt_20]
  impulse_cells: [impulse_20]
  step_cells: [step_20]
  sweep:
    impulse: impulse_10
    step: step_10
    speeds_m_s: [20, 40]

eval_rotorpy:
  seed: 4242
  seeds_per_cell: 1
  variants: [imu_mpc, impc, ppo]
  mass_factor: 1.5
  inertia_factor: 1.5
  airframes: [iris]
  imu: rotorpy
  initial_cells: [tilt_20]
  impulse_cells: []
  step_cells: [step_20]
  dryden: {template: hover, sigmas: [], altitude_m: 10.0}
