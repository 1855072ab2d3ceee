# Heavy hexacopter, 8 kg (15-inch props, e.g. a Tarot 680/960-class survey hexa). Sources: issue 9
# (T/W ~1.6, motor time constant 50-100 ms at 10-15 inch, attitude ~0.2 s): T/W 1.6 (hover thrust
# 0.625), 90 ms, 0.2 s with a 120 deg/s rate limit, 30 deg tilt; LOCAL_POSITION_NED 20 ms late plus
# up to 10 ms jitter (issue 9: 5-40 ms). Drag per kg as quad2kg, body area ~0.15 m^2.
name: hexa8kg
mass_kg: 8.0
gravity_m_s2: 9.8
thrust_to_weight: 1.6
motor_quadratic_factor: 0.0
thrust_time_constant_s: 0.09
drag_linear_n_s_m: [1.6, 1.6, 0.8]
drag_quadratic_n_s2_m2: [0.09, 0.09, 0.15]
attitude_time_constant_s: 0.2
attitude_rate_limit_deg_s: 120.0
tilt_limit_deg: 30.0
sensor:
  rate_hz: 50.0
  pos_noise_m: 0.01
  vel_noise_m_s: 0.05
  latency_s: 0.02
  latency_jitter_s: 0.01
disturbance: none
