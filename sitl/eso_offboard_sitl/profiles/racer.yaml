# Stiff racer, ~0.5 kg (a 5-inch racing / freestyle quadrotor flown on a position estimate). Sources:
# issue 21 (about 0.5 kg, thrust-to-weight 6-10, motors under 10 ms; on an independent simulator a
# vehicle with T/W ~10 and 5 ms motors in gusts is where noise through the ESO saturates the motors):
# four 2207-class motors on 5-inch props give ~1 kg of static thrust each, T/W 8 at 0.5 kg (hover
# thrust 0.125); the motor-propeller time constant of such motors is a few ms to ~10 ms: 8 ms; an
# attitude loop tuned as racers are (rate loop bandwidth of tens of Hz): 0.04 s, 1000 deg/s, 60 deg
# tilt. Position estimate as quad250: 50 Hz, 1 cm / 5 cm/s noise, 10 ms to the companion. Drag per
# kg as quad2kg (0.2 N s/m per kg), body area ~0.015 m^2.
name: racer
mass_kg: 0.5
gravity_m_s2: 9.8
thrust_to_weight: 8.0
motor_quadratic_factor: 0.0
thrust_time_constant_s: 0.008
drag_linear_n_s_m: [0.1, 0.1, 0.05]
drag_quadratic_n_s2_m2: [0.009, 0.009, 0.015]
attitude_time_constant_s: 0.04
attitude_rate_limit_deg_s: 1000.0
tilt_limit_deg: 60.0
sensor:
  rate_hz: 50.0
  pos_noise_m: 0.01
  vel_noise_m_s: 0.05
  latency_s: 0.01
disturbance: none
