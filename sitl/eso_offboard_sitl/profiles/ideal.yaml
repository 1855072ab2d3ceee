# The paper's plant (6): no attitude or motor lag, exact measurements at 200 Hz, generous
# thrust and tilt limits, the Section V disturbance.
name: ideal
mass_kg: 2.0
gravity_m_s2: 9.8
thrust_to_weight: 4.0
motor_quadratic_factor: 0.0
thrust_time_constant_s: 0.0
drag_linear_n_s_m: [0.01, 0.01, 0.01]
drag_quadratic_n_s2_m2: [0.0, 0.0, 0.0]
attitude_time_constant_s: 0.0
attitude_rate_limit_deg_s: 0.0
tilt_limit_deg: 80.0
sensor:
  rate_hz: 200.0
  pos_noise_m: 0.0
  vel_noise_m_s: 0.0
  latency_s: 0.0
disturbance: paper
