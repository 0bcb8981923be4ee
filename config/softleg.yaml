# softleg parameters, standard ROS 2 form: `--ros-args --params-file config/softleg.yaml`.
# Doubles are written with a decimal point (YAML `25` is an integer and is refused for a double).

/**:
  ros__parameters:
    joint_names: [joint1, joint2]
    leg:
      mass: 3.0              # body mass m [kg]
      link_length: 0.35      # length b of each link [m]
      stiffness: 25.0        # spring stiffness k of each joint [N m/rad]
      rest_knee_angle: 2.7   # inner knee angle Upsilon0 at spring rest [rad]
      gravity: 9.81          # [m/s^2]
