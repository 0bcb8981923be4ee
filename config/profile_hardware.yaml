# Plant effects of the `hardware` profile: the real leg's effects on top of the paper's model.
# Dissipation is calibrated so that, as in the paper's experiment, the bang-bang controller with
# alpha = 0.2 .. 0.9 N m and E- = 21 J never reaches 21 J but settles on a steady swing that
# grows with alpha (see docs/GUIDE.md, "Calibration of hardware"). The push is a disturbance input, not part of
# the hardware: it stays off here; set `effects.push_*` for disturbance experiments.
damping: 0.19             # viscous joint damping [N m s/rad]
coulomb_friction: 0.01    # Coulomb friction torque [N m]
coulomb_velocity: 0.05    # smoothing speed of the friction, tanh(v / v_s) [rad/s]
# Link masses: unmodelled extras on top of the leg's own leg.link_mass / leg.link_inertia (0 by
# default), so a controller of the massless leg does not know them (the paper's situation).
lower_link_mass: 0.15     # [kg], at the link midpoint (aluminium link, 35 cm)
lower_link_inertia: 0.0015  # about the link's centre of mass [kg m^2] (uniform bar, m b^2 / 12)
upper_link_mass: 0.15     # [kg]
upper_link_inertia: 0.0015  # [kg m^2]
motor_time_constant: 0.01   # first-order motor lag [s] (position loop of the motor)
motor_rate_limit: 4.0     # largest motor speed [rad/s]
position_noise: 0.0002    # standard deviation of the joint angle noise [rad]
encoder_resolution: 0.00038349519697141027  # 14-bit encoder, 2 pi / 2^14 [rad]
push_force_x: 0.0         # push on the body, forward [N]
push_force_y: 0.0         # push on the body, up [N]
push_time: 0.0            # start of the push [s]
push_duration: 0.0        # duration of the push [s]; 0 = no push
