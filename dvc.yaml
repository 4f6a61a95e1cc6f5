# The stage graph only: every path and knob comes from pipeline/params.yaml.
vars:
  - pipeline/params.yaml

stages:
  generate:
    cmd: impc-pipeline generate --params pipeline/params.yaml
    deps:
      - ${paths.vehicle_file}
      - ${paths.scenarios_dir}
      - impc/sim
      - impc/dynamics
      - impc/sensors
      - impc/estimation
      - impc/control
      - impc/io
      - impc/metrics
      - impc/stages/generate.py
      - impc/stages/sections.py
      - impc/scale
      - impc/baselines/config.py
      - impc/errors.py
      - impc/arrays.py
      - impc/evaluation/names.py
      - impc/imperative/config.py
      - impc/ingest/sources.py
      - impc/reallog/config.py
      - impc/config.py
      - impc/__init__.py
      - impc/runtime.py
    params:
      - pipeline/params.yaml:
          - generate
          - paths.vehicle_file
          - paths.scenarios_dir
          - paths.sim_dir
    outs:
      - ${paths.sim_dir}

  ingest:
    cmd: impc-pipeline ingest --params pipeline/params.yaml
    deps:
      - ${paths.sources_file}
      - ${paths.samples_dir}
      - impc/ingest
      - impc/io
      - impc/stages/ingest.py
      - impc/stages/sections.py
      - impc/estimation/ahrs/config.py
      - impc/baselines/config.py
      - impc/dynamics
      - impc/errors.py
      - impc/arrays.py
      - impc/evaluation/names.py
      - impc/imperative/config.py
      - impc/reallog/config.py
      - impc/scale/config.py
      - impc/sensors
      - impc/sim/config.py
      - impc/sim/scenario.py
      - impc/sim/wind.py
      - impc/config.py
      - impc/__init__.py
      - impc/runtime.py
    params:
      - pipeline/params.yaml:
          - ingest
          - paths.sources_file
          - paths.real_dir
    outs:
      - ${paths.real_dir}

  train:
    foreach: [imu_plus, imu_plus_start, mpc_plus]
    do:
      cmd: impc-pipeline train --variant ${item} --params pipeline/params.yaml
      deps:
        - ${paths.sim_dir}
        - impc/imperative
        - impc/estimation
        - impc/dynamics
        - impc/control
        - impc/io
        - impc/report
        - impc/stages/train.py
        - impc/stages/sections.py
        - impc/baselines/config.py
        - impc/errors.py
        - impc/arrays.py
        - impc/evaluation/names.py
        - impc/ingest/sources.py
        - impc/reallog/config.py
        - impc/scale/config.py
        - impc/sensors
        - impc/sim/config.py
        - impc/sim/scenario.py
        - impc/sim/wind.py
        - impc/config.py
        - impc/__init__.py
        - impc/runtime.py
      params:
        - pipeline/params.yaml:
            - train
            - paths.sim_dir
            - paths.models_dir
      outs:
        - ${paths.models_dir}/${item}

  train_impc:
    cmd: impc-pipeline train --variant impc --params pipeline/params.yaml
    deps:
      # its default objective is separable: assembled from these two (impc/imperative/compose.py)
      - ${paths.models_dir}/mpc_plus
      - ${paths.models_dir}/imu_plus
      - ${paths.sim_dir}
      - impc/imperative
      - impc/estimation
      - impc/dynamics
      - impc/control
      - impc/io
      - impc/report
      - impc/stages/train.py
      - impc/stages/sections.py
      - impc/baselines/config.py
      - impc/errors.py
      - impc/arrays.py
      - impc/evaluation/names.py
      - impc/ingest/sources.py
      - impc/reallog/config.py
      - impc/scale/config.py
      - impc/sensors
      - impc/sim/config.py
      - impc/sim/scenario.py
      - impc/sim/wind.py
      - impc/config.py
      - impc/__init__.py
      - impc/runtime.py
    params:
      - pipeline/params.yaml:
          - train
          - paths.sim_dir
          - paths.models_dir
    outs:
      - ${paths.models_dir}/impc

  train_rounds:
    cmd: impc-pipeline train-rounds --params pipeline/params.yaml
    deps:
      - ${paths.vehicle_file}
      - ${paths.scenarios_dir}
      - impc/imperative
      - impc/sim
      - impc/sensors
      - impc/estimation
      - impc/dynamics
      - impc/control
      - impc/report
      - impc/stages/train_rounds.py
      - impc/stages/sections.py
      - impc/scale
      - impc/baselines/config.py
      - impc/errors.py
      - impc/arrays.py
      - impc/evaluation/names.py
      - impc/ingest/sources.py
      - impc/io
      - impc/metrics
      - impc/reallog/config.py
      - impc/config.py
      - impc/__init__.py
      - impc/runtime.py
    params:
      - pipeline/params.yaml:
          - train_rounds
          - paths.vehicle_file
          - generate.noise
          - paths.scenarios_dir
          - paths.models_dir
    outs:
      - ${paths.models_dir}/rounds_${train_rounds.trainer.variant}

  train_real:
    cmd: impc-pipeline train-real --params pipeline/params.yaml
    deps:
      - ${paths.real_dir}
      - impc/reallog/effectiveness.py
      - impc/reallog/steps.py
      - impc/reallog/replay.py
      - impc/reallog/attitude.py
      - impc/reallog/config.py
      - impc/estimation
      - impc/dynamics
      - impc/io
      - impc/stages/train_real.py
      - impc/stages/sections.py
      - impc/baselines/config.py
      - impc/control
      - impc/errors.py
      - impc/arrays.py
      - impc/evaluation/names.py
      - impc/imperative
      - impc/ingest/sources.py
      - impc/scale/config.py
      - impc/sensors
      - impc/sim/config.py
      - impc/sim/scenario.py
      - impc/sim/wind.py
      - impc/config.py
      - impc/__init__.py
      - impc/runtime.py
    params:
      - pipeline/params.yaml:
          - train_real
          - paths.real_dir
          - paths.models_dir
    outs:
      - ${paths.models_dir}/effectiveness

  train_twin:
    foreach: ${train_twin.sources}
    do:
      cmd: impc-pipeline train --variant twin --data ${paths.real_dir}/${key} --params pipeline/params.yaml
      deps:
        - ${paths.real_dir}/${key}
        - ${paths.samples_dir}
        - ${paths.models_dir}/effectiveness
        - pipeline/vehicles
        - impc/reallog/twin
        - impc/dynamics
        - impc/io
        - impc/sensors
        - impc/sim/vehicle_file.py
        - impc/sim/config.py
        - impc/sim/scenario.py
        - impc/sim/wind.py
        - impc/stages/train_twin.py
        - impc/stages/sections.py
        - impc/estimation/ahrs/config.py
        - impc/reallog/config.py
        - impc/imperative/config.py
        - impc/baselines/config.py
        - impc/evaluation/names.py
        - impc/ingest/sources.py
        - impc/scale/config.py
        - impc/runtime.py
        - impc/config.py
        - impc/errors.py
        - impc/arrays.py
      params:
        - pipeline/params.yaml:
            - train_twin
            - paths.real_dir
            - paths.models_dir
      outs:
        - ${paths.models_dir}/twin/${key}

  eval_twin:
    foreach: ${train_twin.sources}
    do:
      cmd: impc-pipeline eval-twin --twin ${paths.models_dir}/twin/${key} --params pipeline/params.yaml
      deps:
        - ${paths.models_dir}/twin/${key}
        - ${paths.real_dir}/${key}
        - ${paths.samples_dir}
        - ${paths.scenarios_dir}
        - pipeline/vehicles
        - impc/stages/eval_twin.py
        - impc/stages/sections.py
        - impc/reallog/px4_tracking.py
        - impc/reallog/setpoint_steps.py
        - impc/reallog/twin/config.py
        - impc/evaluation
        - impc/control
        - impc/sim
        - impc/sensors
        - impc/estimation
        - impc/dynamics
        - impc/metrics
        - impc/report
        - impc/scale
        - impc/io
        - impc/imperative/config.py
        - impc/reallog/config.py
        - impc/baselines/config.py
        - impc/ingest/sources.py
        - impc/runtime.py
        - impc/config.py
        - impc/errors.py
        - impc/arrays.py
        - impc/__init__.py
      params:
        - pipeline/params.yaml:
            - eval_twin
            - paths.models_dir
            - paths.real_dir
            - paths.twin_dir
            - paths.scenarios_dir
      outs:
        - ${paths.twin_dir}/${key}

  train_ppo:
    cmd: impc-pipeline train-ppo --params pipeline/params.yaml
    deps:
      - ${paths.vehicle_file}
      - impc/baselines
      - impc/sim
      - impc/dynamics
      - impc/sensors
      - impc/estimation
      - impc/stages/train_ppo.py
      - impc/stages/sections.py
      - impc/errors.py
      - impc/arrays.py
      - impc/evaluation/names.py
      - impc/imperative/config.py
      - impc/ingest/sources.py
      - impc/io
      - impc/reallog/config.py
      - impc/scale/config.py
      - impc/config.py
      - impc/__init__.py
      - impc/runtime.py
    params:
      - pipeline/params.yaml:
          - train_ppo
          - paths.vehicle_file
          - paths.models_dir
    outs:
      - ${paths.models_dir}/ppo

  eval:
    cmd: impc-pipeline eval --params pipeline/params.yaml
    deps:
      - ${paths.vehicle_file}
      - ${paths.scenarios_dir}
      - ${paths.models_dir}/imu_plus
      - ${paths.models_dir}/imu_plus_start
      - ${paths.models_dir}/mpc_plus
      - ${paths.models_dir}/impc
      - ${paths.models_dir}/ppo
      - impc/evaluation
      - impc/report
      - impc/sim
      - impc/control
      - impc/imperative
      - impc/baselines
      - impc/metrics
      - impc/stages/eval.py
      - impc/stages/sections.py
      - impc/scale
      - impc/dynamics
      - impc/errors.py
      - impc/arrays.py
      - impc/estimation
      - impc/ingest/sources.py
      - impc/io
      - impc/reallog/config.py
      - impc/sensors
      - impc/config.py
      - impc/__init__.py
      - impc/runtime.py
    params:
      - pipeline/params.yaml:
          - eval
          - paths.vehicle_file
          - paths.scenarios_dir
          - paths.models_dir
          - paths.reports_dir
    outs:
      - ${paths.reports_dir}

  eval_rotorpy:
    cmd: impc-pipeline eval-rotorpy --params pipeline/params.yaml
    deps:
      - ${paths.vehicle_file}
      - ${paths.scenarios_dir}
      - ${paths.models_dir}/imu_plus
      - ${paths.models_dir}/mpc_plus
      - ${paths.models_dir}/impc
      - ${paths.models_dir}/ppo
      - impc/evaluation
      - impc/rotorpy
      - impc/sim
      - impc/sensors
      - impc/estimation
      - impc/control
      - impc/dynamics
      - impc/imperative
      - impc/baselines
      - impc/metrics
      - impc/stages/eval_rotorpy.py
      - impc/stages/sections.py
      - impc/scale
      - impc/errors.py
      - impc/arrays.py
      - impc/ingest/sources.py
      - impc/io
      - impc/reallog/config.py
      - impc/report
      - impc/config.py
      - impc/__init__.py
      - impc/runtime.py
    params:
      - pipeline/params.yaml:
          - eval_rotorpy
          - paths.vehicle_file
          - paths.scenarios_dir
          - paths.models_dir
          - paths.rotorpy_dir
    outs:
      - ${paths.rotorpy_dir}/runs

  report_rotorpy:
    cmd: impc-pipeline report-rotorpy --params pipeline/params.yaml
    deps:
      - ${paths.reports_dir}/flights.csv
      - ${paths.rotorpy_dir}/runs/flights.csv
      - impc/report
      - impc/stages/report_rotorpy.py
      - impc/stages/sections.py
      - impc/estimation/ahrs/config.py
      - impc/baselines/config.py
      - impc/dynamics
      - impc/errors.py
      - impc/arrays.py
      - impc/evaluation/names.py
      - impc/imperative/config.py
      - impc/ingest/sources.py
      - impc/io
      - impc/reallog/config.py
      - impc/scale/config.py
      - impc/sensors
      - impc/sim/config.py
      - impc/sim/scenario.py
      - impc/sim/wind.py
      - impc/config.py
      - impc/__init__.py
      - impc/runtime.py
    params:
      - pipeline/params.yaml:
          - paths.reports_dir
          - paths.rotorpy_dir
    outs:
      - ${paths.rotorpy_dir}/report

# Files inside the stage outputs that DVC shows as metrics and plots.
metrics:
  - ${paths.reports_dir}/metrics.json
  - ${paths.rotorpy_dir}/runs/metrics.json
  - ${paths.rotorpy_dir}/report/metrics.json

plots:
  - ${paths.models_dir}/imu_plus/curves.csv:
      x: iteration
  - ${paths.models_dir}/imu_plus_start/curves.csv:
      x: iteration
  - ${paths.models_dir}/mpc_plus/curves.csv:
      x: iteration
  - ${paths.models_dir}/impc/curves.csv:
      x: iteration
  - ${paths.models_dir}/rounds_${train_rounds.trainer.variant}/rounds.csv:
      x: round
      y: [mass_err, Jxx_err, Jyy_err, Jzz_err]
  - ${paths.models_dir}/ppo/learning_curve.csv:
      x: env_steps
      y: mean_episode_reward
