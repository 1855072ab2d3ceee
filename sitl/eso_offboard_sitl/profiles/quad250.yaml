# 250 g-class quadrotor (3-5 inch props, e.g. a 250 g sub-250 camera/racing frame). Sources: issue 9
# (T/W 3-4, motor time constant 20-30 ms; ~20 ms at 5 inch): T/W 3.5 (hover thrust 0.29), 25 ms; an
# attitude loop tuned fast on such frames (PX4 MC_ROLL_P ~8, rate loop ~25 Hz bandwidth): 0.06 s;
# 45 deg tilt; 50 Hz position estimate with 1 cm / 5 cm/s noise, 10 ms to the companion. Drag per kg
# as quad2kg, body area ~0.012 m^2.
name: quad250
mass_kg: 0.25
gravity_m_s2: 9.8
thrust_to_weight: 3.5
motor_quadratic_factor: 0.0
thrust_time_constant_s: 0.025
drag_linear_n_s_m: [0.05, 0.05, 0.025]
drag_quadratic_n_s2_m2: [0.008, 0.008, 0.012]
attitude_time_constant_s: 0.06
attitude_rate_limit_deg_s: 600.0
tilt_limit_deg: 45.0
sensor:
  rate_hz: 50.0
  pos_noise_m: 0.01
  vel_noise_m_s: 0.05
  latency_s: 0.01
disturbance: none
