# softleg parameters of a robot given by its description (URDF/MJCF with springs), standard ROS 2
# form; softleg-experiment --robot-description FILE [--springs FILE] --mode N --amplitude A reads
# it and sets robot_description, springs_file, mode and the amplitude target on both nodes. No
# robot's values here: the joint names are the description's springs, and each setting not
# given is the model's own (MechanicalModel.controller_defaults) or the controller's default.
# Doubles are written with a decimal point (YAML `25` is an integer and is refused for a double).

# Controller: the mode's Eigenmanifold, the adaptive energy law on the exact normal mode of
# amplitude_target (the mode's modal coordinate, about the equilibrium; softleg-experiment sets
# --amplitude and fits the embedding over twice it). A description's efforts (<limit effort>)
# bound alpha_max and k max_displacement: lower them with --set where the controller says so.
softleg_controller:
  ros__parameters:
    use_sim_time: true
    robot: description
    regulator: adaptive
    # adaptation_kp, adaptation_ki: the model's (a floating base's 50 and 5, sized for its
    # small body-mode energies: models/description/model.py) or the law's 2 and 1.5
    alpha_max: 10.0           # [N m]
    kp: 400.0                 # PD onto the manifold, through M(q) [1/s^2], on the linear modes
    kd: 40.0                  # [1/s]      up to 2 pi velocity_cutoff_hz (resolved_projection)
    velocity_cutoff_hz: 50.0  # [Hz] its lag, 1/wc, delays X(q_m, q_m_dot) and shortens the period:
                              # the 3-link tentacle's mode 1 at 0.1 rad -0.64 % at 20 Hz, -0.27 % at
                              # 50, -0.13 % at 100 (exact 0.7519 s; BENCHMARKS.md)
    max_displacement: 0.5     # [rad]
    state_timeout: 0.1        # [s]
    embedding_file: ''
    embedding_order: 4
    joint_state_topic: /joint_states
    command_topic: /motor_displacement_controller/commands

# Simulator: the description on MuJoCo (softleg_sim.description), from rest at its equilibrium;
# its joints' damping and friction are the description's <dynamics>. Profile ideal: of the
# effects only effects.damping (on each spring angle), effects.position_noise and
# effects.encoder_resolution apply.
softleg_simulator:
  ros__parameters:
    robot: description
    mode: lockstep
    rate: 1000.0
    profile: ideal
    seed: 0
    duration: 0.0
    lockstep_timeout: 0.5
    displacement_limit: 1.0
    max_substep: 0.001        # longest MuJoCo step [s]; a stiff fixed base (its fastest spring
                              # mode beyond h omega = 1) steps shorter, by semi-implicit Euler
                              # (softleg_sim.description.EULER_STEP: the n-link tentacle)
    joint_state_topic: /joint_states
    command_topic: /motor_displacement_controller/commands

softleg_recorder:
  ros__parameters:
    topics: [/clock, /joint_states, /motor_displacement_controller/commands,
             /softleg_controller/state, /diagnostics]
