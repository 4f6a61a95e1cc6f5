# The stage graph only: every path and knob comes from pipeline/params.yaml.
vars:
  - pipeline/params.yaml

stages:
  generate:
    cmd: impc-pipeline generate --params pipeline/params.yaml
    deps:
      - ${paths.scenarios_dir}
      - impc/sim
      - impc/dynamics
      - impc/sensors
      - impc/estimation
      - impc/control
      - impc/io
      - impc/metrics
      - impc/stages/generate.py
      - impc/stages/config.py
    params:
      - pipeline/params.yaml:
          - generate
          - paths.scenarios_dir
          - paths.sim_dir
    outs:
      - ${paths.sim_dir}

  ingest:
    cmd: impc-pipeline ingest --params pipeline/params.yaml
    deps:
      - ${paths.sources_file}
      - ../shared/data/real/px4_real_flight_stabilized.ulg
      - ../shared/data/real/px4_sitl_mission_groundtruth.ulg
      - ../shared/data/real/px4_handheld_tilt.ulg
      - ../shared/data/real/ros1_husky_imu.bag
      - impc/ingest
      - impc/io
      - impc/stages/ingest.py
      - impc/stages/config.py
    params:
      - pipeline/params.yaml:
          - ingest
          - paths.sources_file
          - paths.real_dir
    outs:
      - ${paths.real_dir}
