# The QUALITY.md Q2 vehicle: 2 kg quadrotor, thrust-to-weight 2 (hover thrust 0.5 with a linear
# motor curve), attitude loop 0.1 s with a rate limit, 35 deg tilt, position estimate 50 Hz with
# 1 cm / 5 cm/s noise, and the paper's disturbance tau_d = (6 sin t, 4 cos t, 8 sin t cos t) N.
name: realistic
mass_kg: 2.0
gravity_m_s2: 9.8
thrust_to_weight: 2.0
motor_quadratic_factor: 0.0
thrust_time_constant_s: 0.02
drag_linear_n_s_m: [0.01, 0.01, 0.01]
drag_quadratic_n_s2_m2: [0.0, 0.0, 0.0]
attitude_time_constant_s: 0.1
attitude_rate_limit_deg_s: 220.0
tilt_limit_deg: 35.0
sensor:
  rate_hz: 50.0
  pos_noise_m: 0.01
  vel_noise_m_s: 0.05
  latency_s: 0.0
disturbance: paper
