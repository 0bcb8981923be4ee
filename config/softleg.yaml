# softleg parameters, standard ROS 2 form: `--ros-args --params-file config/softleg.yaml`.
# Doubles are written with a decimal point; an integer (YAML `25`) is taken for a double too.

/**:
  ros__parameters:
    joint_names: [joint1, joint2]
    leg:
      mass: 3.0              # body mass m [kg]
      link_length: 0.35      # length b of each link [m]
      stiffness: 25.0        # spring stiffness k of each joint [N m/rad]
      rest_knee_angle: 2.7   # inner knee angle Upsilon0 at spring rest [rad]
      gravity: 9.81          # [m/s^2]
      link_mass: 0.0         # mass of each link at its midpoint [kg]; 0.0: massless (paper)
      link_inertia: 0.0      # inertia of each link about its centre [kg m^2]

# Controller node (softleg-controller). Defaults calibrated in simulation (test/test_controller.py,
# closed loop on the paper's polar model at 1 kHz): from rest at the equilibrium, bang_bang with
# alpha = 0.5 N m brings E(X, Xdot) into [21, 22] J after ~9 s, r within 0.2 mm RMS of X.
# Same model: alpha 0.9 -> 5.3 s, alpha 0.2 -> 23 s; window +-0.05 rad -> 16 s; kp 200, kd 28 or
# a 50 Hz cutoff also pass (a 50 Hz cutoff halves the manifold error: less velocity lag).
# Changeable at run time (next step): every parameter but the leg, joint_names, topics, embedding_*.
softleg_controller:
  ros__parameters:
    use_sim_time: true        # the simulator's /clock drives the watchdog; false on hardware
    regulator: bang_bang      # energy law: bang_bang (paper eq. 3) | continuous (theta_dot (E* - E))
                              # | adaptive (PI on E* - E, softleg_control/control/regulators.py)
    alpha: 0.5                # energy action gain [N m]: tau_theta = alpha tau_E (paper: 0.2 .. 0.9)
    alpha_max: 10.0           # adaptive: bound of |alpha| [N m] (also k max_displacement = 12.5)
    adaptation_kp: 2.0        # adaptive: PI gains on E* - E, [N m/J] and [N m/(J s)]; the loop
    adaptation_ki: 1.5        # s^2 + (D' + c kp) s + c ki is stable for any positive gains
    amplitude_target: 0.0     # adaptive: swing amplitude [rad] via the exact normal mode; 0 = band
    energy_lower: 21.0        # band E- [J] (paper)
    energy_upper: 22.0        # band E+ [J] (paper); continuous law targets the centre 21.5 J
    window_lower: -0.1        # gate on theta [rad], < 0: energy is injected only near theta = 0
    window_upper: 0.1         # [rad], > 0; 0.1 rad = about a third of the 0.28 rad swing at 21 J
    kp: 400.0                 # PD on r - X [1/s^2]: with kd, critically damped at 20 rad/s,
    kd: 40.0                  # [1/s]; 1.6x the radial mode (12.7 rad/s), 4x the swing (4.9)
    velocity_cutoff_hz: 20.0  # high-pass velocity filter [Hz]: lag 1/wc = 8 ms, 2 deg at the swing
    max_displacement: 0.5     # motor displacement saturation [rad] (12.5 N m of joint torque)
    state_timeout: 0.1        # [s] watchdog: no joint state for this long -> safe command; a gap
                              # this long between stamps restarts the velocity filter
    max_state_age: 0.007      # [s] a joint state older than this by the clock (/clock) -> safe
                              # command: too late to act on (0 = no check; the node's default)
    min_knee_bend: 0.1        # [rad] x1 - x2 below this (near the straight leg) -> safe command
    max_joint_angle: 6.283185307179586  # [rad] |joint position| beyond this -> bad input
    embedding_file: ''        # Eigenmanifold file (softleg-manifold); '' = fit at start-up
    embedding_order: 4        # polynomial order of the fit at start-up (paper: 4)
    embedding_amplitude: 0.0  # fit domain [rad]; 0 = 1.3 x the swing of the band's E+ (0.494 rad)
    joint_state_topic: /joint_states
    command_topic: /motor_displacement_controller/commands

# Simulator node (softleg-simulator): the joint-space plant in place of the hardware.
# Its leg is the /** one (link masses leg.link_mass, leg.link_inertia included: what the
# controller knows); a profile's link masses are unmodelled extras on top of them.
# Effects (damping, friction, link masses, motor lag, sensor noise, push) come from
# config/profile_<profile>.yaml; each is also a parameter `effects.<name>` overriding the preset
# (e.g. -p effects.damping:=0.1). Read-only (restart to change): leg, joint_names, topics, mode,
# rate, profile, seed, initial*, max_substep. The rest may change at run time.
softleg_simulator:
  ros__parameters:
    mode: lockstep            # lockstep: step when the command for the last state arrives
                              # (deterministic); realtime: wall timer at rate, like hardware
    rate: 1000.0              # control / simulation rate [Hz]; stamps are k * round(1e9 / rate) ns
    profile: hardware         # effects preset: ideal (the paper's model) | hardware
    seed: 0                   # seed of the position sensor noise
    initial:
      theta: 0.05             # initial swing angle [rad]
      r: 0.0                  # initial leg length [m]; 0.0 = the equilibrium r*
      theta_dot: 0.0          # [rad/s]
      r_dot: 0.0              # [m/s]
    initial_command: [0.0, 0.0]  # motor displacements [rad] held until the first command
    duration: 0.0             # simulated time [s] after which the run is complete (0 = forever)
    lockstep_timeout: 0.5     # [s] wall clock: no command for this long -> hold the last, step
    command_timeout: 0.02     # [s] wall clock, realtime: no command for this long -> safe
                              # command (a command held longer answers a state the leg has
                              # left: the PD on r does not survive 10 ms each way)
    max_lag: 0.02             # [s] wall clock, realtime: a period stepped this late (the node
                              # starved) -> safe command for it, its state not published
    cpu_latency_us: -1        # >= 0: hold /dev/cpu_dma_latency at this [us] while running (0: idle
                              # CPUs do not halt; needs write access); -1: leave it alone
    displacement_limit: 1.0   # commands with |d_i| beyond this [rad] are rejected
    fall_angle: 1.2           # [rad]: |theta| beyond this ends the run (the leg fell)
    max_substep: 0.001        # longest RK4 substep [s] (error ~3e-10 rad over 5 s at 1 ms)
    joint_state_topic: /joint_states
    command_topic: /motor_displacement_controller/commands

# Recorder node (softleg-record): raw subscriptions, rosbag2 bag with MCAP storage.
# QoS reliable, volatile, keep last qos_depth. Bag time = header stamp (sim time) for stamped
# types, else the newest /clock received before the message: simulated time throughout, with
# no use_sim_time (its time source would take every /clock a second time, a wake-up each).
# The bag directory is per run: -p output:=DIR (default softleg_<UTC date-time>).
softleg_recorder:
  ros__parameters:
    topics: [/clock, /joint_states, /motor_displacement_controller/commands,
             /softleg_controller/state, /diagnostics]
    storage: mcap             # mcap | sqlite3
    qos_depth: 1000           # subscription history [messages]: 1 s at 1 kHz
    flush_period: 1.0         # [s] wall clock: a killed run loses at most this much
    discovery_period: 0.2     # [s] wall clock: search for topics of unknown type
