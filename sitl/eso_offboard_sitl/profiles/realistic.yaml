# The Q2 vehicle: the 2 kg quadrotor class (quad2kg.yaml, where the sources are), without its body and
# rotor drag: the paper's C = 0.01 N s/m only (the mock's physics tests check exact accelerations here).
# Sources: mass and thrust-to-weight 2 (hover thrust 0.5) are the docs/quality.md Q2 vehicle; motor time
# constant ~50 ms for 10-inch props (issue 9 "Real vehicles": 20 ms at 5 inch, 50-100 ms at 10-15 inch);
# attitude loop ~0.1 s (PX4 MC_ROLL_P 6.5 -> 1/6.5 s = 0.15 s on the angle alone, faster with the rate loop
# feed-forward; 0.1 s as in the original profile); LOCAL_POSITION_NED reaches a companion 5-40 ms after
# its estimate (issue 9): 20 ms plus up to 10 ms jitter. Drag: rotor drag ~0.2 N s/m per kg (Faessler et
# al., "Differential flatness of quadrotor dynamics subject to rotor drag", RA-L 2018: 0.2-0.5 1/s) and
# body drag 0.5 rho Cd A with A ~0.04 m^2, Cd ~1: 0.025 N s^2/m^2.
name: realistic
mass_kg: 2.0
gravity_m_s2: 9.8
thrust_to_weight: 2.0
motor_quadratic_factor: 0.0
thrust_time_constant_s: 0.05
drag_linear_n_s_m: [0.01, 0.01, 0.01]
drag_quadratic_n_s2_m2: [0.0, 0.0, 0.0]
attitude_time_constant_s: 0.1
attitude_rate_limit_deg_s: 220.0
tilt_limit_deg: 35.0
sensor:
  rate_hz: 50.0
  pos_noise_m: 0.01
  vel_noise_m_s: 0.05
  latency_s: 0.02
  latency_jitter_s: 0.01
disturbance: paper
