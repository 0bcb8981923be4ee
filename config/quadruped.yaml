# softleg parameters of the planar soft quadruped (docs/MODEL.md section 9), standard ROS 2 form:
# `--ros-args --params-file config/quadruped.yaml`; softleg-experiment --robot quadruped reads it.
# Doubles are written with a decimal point (YAML `25` is an integer and is refused for a double).

# The body (quadruped.body_mass 12 kg, quadruped.pitch_inertia 0.4 kg m^2, quadruped.hip_offset
# 0.3 m) takes its defaults; set it here under /** (the controller and the simulator declare
# quadruped.*, read-only: the model and its embedding are built at start-up).
/**:
  ros__parameters:
    joint_names: [front_left_joint1, front_left_joint2, front_right_joint1, front_right_joint2,
                  hind_left_joint1, hind_left_joint2, hind_right_joint1, hind_right_joint2]
    leg:                     # the four legs (section 1; the leg's mass is not used)
      link_length: 0.35      # [m]
      stiffness: 25.0        # [N m/rad]
      rest_knee_angle: 2.7   # [rad]
      gravity: 9.81          # [m/s^2]
      link_mass: 0.0         # [kg] what the controller knows (the plant's links: see below)
      link_inertia: 0.0      # [kg m^2]

# Controller: one mode's Eigenmanifold (sway | heave | pitch), the adaptive energy law on the
# exact normal mode of amplitude_target (the mode's dominant coordinate: x [m] for sway, z [m]
# for heave, psi [rad] for pitch; 0 = the centre of the energy band). The generalized forces go
# to the eight joints by least norm (QuadrupedModel.joint_torques). Measured on MuJoCo (REPORT.md,
# "The soft quadruped"): adaptation_kp 20 N/J brings each mode to its target in a few periods;
# the small ki only carries dissipation (none on the ideal profile). A 50 Hz velocity cutoff:
# the pitch mode is 30.9 rad/s, where 20 Hz lags 14 degrees.
softleg_controller:
  ros__parameters:
    use_sim_time: true
    robot: quadruped
    mode: sway
    regulator: adaptive
    amplitude_target: 0.05    # sway 0.05 m (heave 0.01 m, pitch 0.02 rad)
    adaptation_kp: 20.0       # [N/J] (N m/J for pitch)
    adaptation_ki: 0.5
    alpha_max: 10.0
    energy_lower: 79.09       # band [J] (equilibrium 79.0537 J); used when amplitude_target is 0
    energy_upper: 79.11
    window_lower: -0.1        # gate on the modal coordinate [m or rad]
    window_upper: 0.1
    kp: 400.0                 # PD onto the manifold, through M(q) [1/s^2]
    kd: 40.0                  # [1/s]
    velocity_cutoff_hz: 50.0
    max_displacement: 0.5     # [rad]
    state_timeout: 0.1        # [s]
    min_knee_bend: 0.1        # [rad]
    embedding_file: ''
    embedding_order: 4
    embedding_amplitude: 0.1  # fit domain: twice the target (softleg-experiment sets 2 A)
    joint_state_topic: /joint_states
    command_topic: /motor_displacement_controller/commands

# Simulator: the quadruped on MuJoCo (engine mujoco), from rest at the pinned model's
# equilibrium. Profile: ideal. The hardware profile's 0.15 kg links leave the feet-pinned
# quadruped without an equilibrium (each leg leans forward under its links and the soft sway,
# 36.75 N/m, gives way), so the simulator refuses them; its other effects can be set one by one
# (effects.damping, effects.position_noise, ...). MuJoCo needs mass on the links: the plant's
# links carry at least 1 g (unmodelled; sway -0.2 %).
softleg_simulator:
  ros__parameters:
    robot: quadruped
    engine: mujoco
    mode: lockstep
    rate: 1000.0
    profile: ideal
    seed: 0
    duration: 0.0
    lockstep_timeout: 0.5
    displacement_limit: 1.0
    fall_angle: 0.5           # [rad]: |psi| beyond this ends the run
    max_substep: 0.001
    joint_state_topic: /joint_states
    command_topic: /motor_displacement_controller/commands

softleg_recorder:
  ros__parameters:
    robot: quadruped          # the description and /tf in the bag (/tf needs /body/odometry)
    topics: [/clock, /joint_states, /motor_displacement_controller/commands,
             /softleg_controller/state, /diagnostics, /body/odometry, /feet/contacts]
    storage: mcap
    qos_depth: 1000
    flush_period: 1.0
    discovery_period: 0.2
