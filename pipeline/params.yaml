# The pipeline's configuration: one section per stage plus `paths`, the only place paths
# are written. Stages read their section with unknown keys rejected; `--set key=value`
# overrides a value for one run.
paths:
  scenarios_dir: pipeline/scenarios
  vehicle_file: pipeline/vehicles/iris.yaml   # the vehicle generate, train_rounds, train_ppo, eval, eval_rotorpy fly
  sources_file: pipeline/sources.yaml
  samples_dir: datasets/samples   # the sample real logs, tracked by git (MANIFEST.md, licences)
  sim_dir: datasets/sim
  real_dir: datasets/real
  models_dir: datasets/models
  reports_dir: datasets/reports
  rotorpy_dir: datasets/rotorpy   # eval_rotorpy: runs/ (RotorPy flights); report_rotorpy: report/ (beside ours)
  twin_dir: datasets/twin         # eval_twin: the controllers flown on each identified twin (NAME/)

executor:                 # where generate, eval, eval_rotorpy, eval_twin and train_rounds fly (docs/SCALE.md);
  kind: processes         # never changes the outputs. local: this process, no Ray | processes: shards on
  workers: 2              #   `workers` spawned processes of this machine | ray: each shard a Ray task
  address: auto           # ray: auto (the `ray start` cluster here) | host:port | ray://host:port | null (embedded)
  num_cpus: 1             # ray: CPUs reserved per shard task
  embedded_cpus: null     # ray, address null: CPUs of the embedded Ray (null: all)
  connect_timeout_s: 30   # ray: an unreachable head is an error after this, s
  max_retries: 3          # ray: reruns of a shard whose worker process died
  max_pending: 64         # ray, processes: shards submitted ahead of the results collected

ingest:
  only: []            # source names; empty: every source in sources.yaml
  quality:
    gap_factor: 2.5       # a gap is a time step > gap_factor x the median step
    rate_window_s: 1.0    # window over which the sample rate is estimated, s
    rate_tolerance: 0.2   # relative change of the windowed rate flagged as a rate change

generate:
  seed: 2025
  batch_size: 64          # flights simulated together
  controller:             # IMU+MPC flown to collect the data, with the initial guess
    mass_factor: 1.5      # believed mass = true mass x 1.5 (DESIGN §5: 50 % off)
    inertia_factor: 1.5
    horizon: 20
    dt_s: 0.02
  noise:
    control_noise_std: 1.0e-4
    attitude_noise_std_rad_s2: 8.73e-2
    imu_unit_seed: 0
    noise_free: false
  train:
    scenarios: [hover, tilt_10, tilt_15, tilt_20, impulse_10, step_10]
    flights_per_scenario: 8
    flights_of: {hover: 96}   # hover torques only reject noise: the 0° inertia needs the data (docs/TRAINING.md)
  test:
    scenarios: [hover, tilt_10, tilt_15, tilt_20, impulse_10, step_10]
    flights_per_scenario: 2

train:
  data_dir: null          # flights to learn from; null: <paths.sim_dir>/train
  trainer:
    variant: mpc_plus     # overridden by `impc-pipeline train --variant`
    objective: replay     # replay (logged control) | bilevel (re-solved d-MPC); see docs/TRAINING.md
    seed: 0
    iterations: 400
    steps_per_batch: 0    # 0: every logged step in each batch
    network_steps_per_batch: 4096 # the denoiser's supervision: a seeded subset (docs/TRAINING.md "Speed")
    lr_params: 0.05
    lr_network: 0.002
    supervised_weight: 1.0
    impc_coupling: decoupled      # impc: θ on classic samples, network on supervision (+ consistency)
    fallback_ramp: 0.25           # denoiser envelope: blend the correction to zero from
    fallback_margin: 0.25         #   (1 + margin) z_max to (1 + margin + ramp) z_max of the
    fallback_hold_s: 1.0          #   training windows' z-scores, decaying back over hold_s (docs/TRAINING.md)
    consistency_weight: 0.0       # impc: dynamics-consistency on the network (0.1: 0.831 vs 0.828 held-out)
    consistency_start: 0.5
    start_bias_samples: 4         # imu_plus_start: the first control period's gyro samples (docs/TRAINING.md)
    initial_mass_factor: 1.5      # start 50 % off the truth
    initial_inertia_factor: 1.5
    learn_off_diagonal: true
    checkpoint_every: 50
    mpc_horizon: 20
    start_rate:           # the model's start rate: kalman (closed-loop bias removed) | sample
      kind: kalman
      gyro_white_rad_sqrt_s: 2.3271e-05   # Epson M-G365 ARW 0.08 deg/sqrt(h)
      process_rad_s_sqrt_s: 2.7607e-03    # 8.73e-2 rad/s^2 per 1 kHz step
    loss:
      attitude_weight: 1.0e4
      rate_weight: 1.0e3
      velocity_weight: 1.0e3
      position_weight: 0.0
      robust: cauchy
      huber_delta: 2.0
      supervised_robust: squared  # ρ of the AirIMU supervision (Cauchy there: held-out RMSE +26 %)
    denoiser:
      window: 10
      encoder_width: 64
      decoder_width: 64
      gyro_scale_rad_s: 0.01
      accel_scale_m_s2: 0.1
      covariance_head: false

train_rounds:             # `impc-pipeline train-rounds`: on-policy rounds, the bi-level objective
  rounds:                 # (docs/TRAINING.md "On-policy rounds")
    rounds: 120
    iterations_per_round: 1   # the paper's online scheme; more per round breaks first_order
    scenarios: [hover, tilt_10, tilt_15, tilt_20]
    flights_per_scenario: 1
    seed: 11
  trainer:
    variant: mpc_plus
    objective: bilevel
    bilevel_gradient: first_order  # implicit (exact) cannot see the mass (docs/TRAINING.md)
    seed: 0
    lr_params: 0.05
    initial_mass_factor: 1.5
    initial_inertia_factor: 1.5
    learn_off_diagonal: true
    mpc_horizon: 20
    start_rate:
      kind: kalman
      gyro_white_rad_sqrt_s: 2.3271e-05
      process_rad_s_sqrt_s: 2.7607e-03
    loss:
      attitude_weight: 1.0e4
      rate_weight: 1.0e3
      velocity_weight: 1.0e3
      robust: cauchy
      huber_delta: 2.0

train_real:               # `impc-pipeline train-real`: real PX4 logs (replay)
  sources: [px4_real_flight_stabilized, px4_sitl_mission_groundtruth]
  attitude_sources: [px4_sitl_mission_groundtruth]   # have /ground_truth: attitude RMSE
  effectiveness:
    holdout_fraction: 0.2   # the last 20 % of the flight is held out
    delay_steps: 0
    thrust_offset: false
  replay:                   # denoiser + gains on the replay residual (no ground truth used)
    enabled: true
    seed: 0
    iterations: 100
    pairs_per_batch: 512
    lr_network: 1.0e-3
    lr_gains: 1.0e-2
    denoiser: {window: 10, encoder_width: 32, decoder_width: 32}
  attitude:                 # denoiser supervised on ground-truth attitude (AirIMU)
    holdout_fraction: 0.2
    window_samples: 20
    seed: 0
    iterations: 100
    lr_network: 1.0e-3
    denoiser: {window: 10, encoder_width: 32, decoder_width: 32}

train_twin:               # `impc-pipeline train --variant twin --data datasets/real/NAME`: a twin vehicle file
  vehicle:                # a log not named in sources (--set vehicle.mass_kg=1.2)
    mass_kg: null         # null: the twin stays in effectiveness units (per kg)
    geometry_file: null   # vehicle file whose X geometry is assumed where the log has no CA_ROTOR (null: the Iris)
  sources:                # dvc's train_twin foreach: the ingested logs with setpoints (/control)
    px4_real_flight_stabilized: {mass_kg: null}   # mass unknown (a generic quad X, SYS_AUTOSTART 4001)
    px4_sitl_mission_groundtruth: {mass_kg: 1.5, geometry_file: pipeline/vehicles/iris.yaml}  # PX4 Gazebo Iris
  fit:
    setpoint_hold: auto   # linear between setpoints logged below half the IMU rate (actuator_controls_0 at 10 Hz)
    select_horizon_s: 0     # 0.25: candidate fits judged by their open-loop replay at 0.25 s (docs/TWIN.md: within noise here, 2x the time)
    delay_max_s: 0.06
    tau_max_s: 0.08
    bootstrap: {replicates: 40, blocks: 20, seed: 0, level: 0.95}

eval_twin:                # `impc-pipeline eval-twin --twin datasets/models/twin/NAME`: fly on the twin
  seed: 4242
  seeds_per_cell: 10
  nominal_file: pipeline/vehicles/iris.yaml  # what IMU+MPC believes without identification
  initial_cells: [tilt_10, tilt_15, tilt_20]
  impulse_cells: [impulse_10, impulse_15, impulse_20]
  step_cells: [step_10, step_15, step_20]

train_ppo:                # `impc-pipeline train-ppo`: RL baseline on the simulator
  total_timesteps: 600000
  n_envs: 16
  seed: 0
  env:
    max_wind_m_s: 10.0    # the paper trains PPO with wind up to 10 m/s only
    max_initial_deg: 20.0

eval:
  seed: 4242
  seeds_per_cell: 10
  # the paper's rows, then the AHRS filters with the same MPC (docs/ESTIMATORS.md)
  # and the start bias (docs/TRAINING.md): IMU(start), the classic integration of the gyro
  # less each flight's start bias; IMU⁺(start), the paper's denoiser on those samples
  variants: [imu_mpc, imu_plus_mpc, imu_mpc_plus, impc, ppo, madgwick_mpc, mahony_mpc, fusion_mpc,
             imu_start_mpc, imu_plus_start_mpc]
  mass_factor: 1.5        # the initial guess IMU+MPC and IMU+ +MPC fly with
  inertia_factor: 1.5
  initial_cells: [tilt_10, tilt_15, tilt_20]
  impulse_cells: [impulse_10, impulse_15, impulse_20]
  step_cells: [step_10, step_15, step_20]
  sweep:
    impulse: impulse_10
    step: step_10
    speeds_m_s: [10, 15, 20, 25, 30, 35, 40, 45, 50, 60]
  # IMU+MPC flown believing these x the true mass and inertia, in the cells where iMPC is
  # worse than IMU+MPC: the control gap's cause (report "Where iMPC is worse")
  belief_factors: [1.0, 1.25, 1.5, 1.75]   # above 1.92 x the Iris mass its rotors cannot hover
  ahrs:                   # the AHRS rows' gains: each library's defaults (docs/ESTIMATORS.md)
    madgwick: {beta_rad_s: 0.033}
    mahony: {k_p_1_s: 1.0, k_i_1_s2: 0.3}
    fusion: {gain: 0.5, gyroscope_range_deg_s: 450.0, acceleration_rejection_deg: 10.0,
             rejection_timeout_s: 5.0}
    engine: batched       # batched (vectorised, held equal to the library) | library

eval_rotorpy:             # `impc-pipeline eval-rotorpy`: the variants in RotorPy (docs/ROTORPY.md)
  seed: 4242              # = eval.seed (flight seeds follow the cell's index in the grid)
  seeds_per_cell: 10
  variants: [imu_mpc, imu_plus_mpc, imu_mpc_plus, impc, ppo]
  mass_factor: 1.5
  inertia_factor: 1.5
  # Reduced for time (docs/ROTORPY.md): the full grid on both airframes took 22 CPU-min;
  # add the 10/15 m/s gust cells with --set for the full comparison.
  airframes: [iris, hummingbird]  # hummingbird: RotorPy's own airframe (PPO not flown there)
  imu: rotorpy            # rotorpy (its Imu at Epson grade) | epson (our model on RotorPy's truth)
  initial_cells: [tilt_10, tilt_15, tilt_20]
  impulse_cells: [impulse_20]
  step_cells: [step_20]
  dryden:
    template: hover
    sigmas: [250, 1000]   # RotorPy DrydenGust sig_wind; RMS wind in the report
    altitude_m: 10.0
