# Micro quadrotor, ~30 g (Crazyflie 2.1 class). Sources: Bitcraze Crazyflie 2.1 datasheet (27 g, max
# takeoff weight 42 g: thrust-to-weight ~2 with a little payload -> 2.0 here); attitude response ~0.14 s
# and T/W 2 as in the independent simulator of issue 9; small brushed motors with 45 mm props respond in
# ~20-30 ms (Förster, "System Identification of the Crazyflie 2.0 Nano Quadrocopter", ETH 2015, reports
# a first-order motor time constant of this order): 25 ms. Position from an external system at 50 Hz,
# 5 mm / 3 cm/s noise, 10 ms to the companion. Drag per kg as quad2kg; body area ~0.004 m^2.
name: micro
mass_kg: 0.03
gravity_m_s2: 9.8
thrust_to_weight: 2.0
motor_quadratic_factor: 0.0
thrust_time_constant_s: 0.025
drag_linear_n_s_m: [0.006, 0.006, 0.003]
drag_quadratic_n_s2_m2: [0.0025, 0.0025, 0.004]
attitude_time_constant_s: 0.14
attitude_rate_limit_deg_s: 400.0
tilt_limit_deg: 35.0
sensor:
  rate_hz: 50.0
  pos_noise_m: 0.005
  vel_noise_m_s: 0.03
  latency_s: 0.01
disturbance: none
