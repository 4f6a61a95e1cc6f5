# Real logs to ingest (stage `ingest`); files relative to the repo root.
# topics: source topic (ULog: message name) -> schema topic; omitted: defaults of the kind.
sources:
  - name: px4_real_flight_stabilized
    file: datasets/samples/px4_real_flight_stabilized.ulg
    kind: ulog
    segment: {select: in_air}
  - name: px4_sitl_mission_groundtruth
    file: datasets/samples/px4_sitl_mission_groundtruth.ulg
    kind: ulog
    segment: {select: in_air}
  - name: px4_handheld_tilt
    file: datasets/samples/px4_handheld_tilt.ulg
    kind: ulog
    segment: {select: all}  # never armed: the whole log
  - name: ros1_husky_imu
    file: datasets/samples/ros1_husky_imu.bag
    kind: ros1
    topics:
      /imu/data: /imu
      /husky_velocity_controller/odom: /estimate
