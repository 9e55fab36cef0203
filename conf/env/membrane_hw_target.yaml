# @package _global_
# Membrane robot hardware, move-to-target (docs/design.md, "Environments", docs/hardware.md): the spaces of
# membrane_target, so that a policy trained there transfers:
#   python train.py env=membrane_hw_target env.port=/dev/serial/by-id/... init_from=<sim run dir>
# env.port=emulator starts the device emulator (MuJoCo behind a pseudo-terminal) for a dry run.
env:
  name: membrane_hw_target
  backend: gym
  id: MembraneHardware-v0
  # the serial port: a device (a /dev/serial/by-id/ link survives re-plugging), a pty, a pyserial
  # URL, or "emulator"
  port: emulator
  # the camera: a device index (0), a device path or stream URL OpenCV opens, an image file another
  # process keeps replacing (the standalone emulator's frame.bmp), or "emulator" (port=emulator only)
  camera: emulator
  # the tracker calibration file (python -m torchrl_mbae_envs.membrane.calibrate); null takes the emulator's
  calibration: null
  kwargs:
    port: ${env.port}
    camera: ${env.camera}
    calibration: ${env.calibration}
    # the simulation's control rate
    control_rate_hz: 50
    safety:
      # pin travel (u) and speed (u/s) the commands keep within: the firmware's clamps
      travel: [0.0, 6.5]
      max_pin_speed: 25.0
      # u/s²: rest to full speed in one 50 Hz period, a full reversal in two
      max_pin_acceleration: 1250.0
      # what ends an episode: 60 ms without the ball, 100 ms of identical frames, 3 commands without
      # a reply (60 ms, under the firmware's 100 ms watchdog), a reply after 40 ms, a pause of the
      # loop longer than the watchdog (the robot stood still, so the transition would be wrong)
      max_lost_frames: 3
      max_frozen_frames: 5
      max_missed_replies: 3
      max_reply_latency_s: 0.04
      max_step_gap_s: 0.1
    tracker:
      # u/s; a faster jump of the detection is a mistracked blob (a toss is about 25 u/s)
      max_speed: 100.0
      # the frame's inner rectangle, u
      workspace: [[0.0, -5.0], [26.7, 30.0]]
    toss: true
    # the longest reset move is the whole travel at the firmware's 5 u/s: 1.3 s
    reset_timeout_s: 5.0
    reset_attempts: 3
    # reconnection: 5 tries, waiting 0.5, 1, 2 and 4 s between them
    connect_attempts: 5
    retry_delay_s: 0.5
    reply_timeout_s: 0.2
    # MembraneEmulator options, used with port=emulator only; reset_speed is the firmware's
    emulator:
      seed: 0
      camera_size: [640, 480]
      reset_speed: 5.0
  max_episode_steps: 256
  # the policy expects what it was trained on: with init_from/resume the simulation run's statistics
  # are used; a run from scratch measures them over 250 random steps (5 s)
  obs_norm: true
  obs_norm_init_steps: 250
  parallel: false
# one robot. Each batch ends with updates, which pause the control loop for longer than
# max_step_gap_s (the robot stands still meanwhile, and the episode in progress truncates). A batch
# of one episode's length puts the pauses between episodes, where the robot resets anyway; the
# batch reaches the transition log (and a checkpoint) as soon as it ends, so a session that dies
# outright (power, SIGKILL) loses at most the episode in progress, and Ctrl-C loses nothing.
collector:
  num_envs: 1
  frames_per_batch: 256
  total_frames: 15_104
  # a transferred policy acts from the first step; from scratch, raise it
  init_random_frames: 0
replay_buffer:
  # every batch is on disk as soon as it is collected
  transition_log: true
checkpoint:
  every_frames: 256
# the evaluation env shares the robot with the training env
eval:
  every_frames: 2_560
  episodes: 2
  num_envs: 1
