# Vehicle-class defaults for a stiff 0.5 kg racer: sitl/eso_offboard_sitl/profiles/racer.yaml has the numbers and their
# sources (mass 0.5 kg, thrust-to-weight 8, motor lag 8 ms, attitude lag 0.04 s, LOCAL_POSITION_NED
# 10 ms late). The observer gains follow the rule in eso_offboard/core/observer.py gains_for_loop
# (docs/robustness.md): base gains 5 / 15 / 50 (kappa 5, alpha 0.8) time-scaled so that the linear
# bandwidth inside the ball r0 = 0.4503 m (the residual's noise scale sqrt(3) (pos noise + kappa vel
# noise), observer.ball_for_noise) is 1.5 / tau_u, tau_u = motor lag + latency + 20 ms margin + half
# the 20 ms sample period = 48 ms; the ESO input models the motor lag and the nominal latency. The
# linear-ESO baseline: linear_eso.linear_gains_for_loop with the class's factor 0.8 (LINEAR_BETA, its
# best in scripts/benchmarks/linear_eso_sweep.py), the same input model. Controller: (23) with eps_e
# 5 cm, eps_s 0.2; P and lambda as the 250 g class.
vehicle:
  mass_kg: 0.5
  hover_thrust: 0.1250
  thrust_min: 0.05
  thrust_max: 1.0
observer:
  kind: holder
  holder:
    alpha: 0.8
    kappa: 5.0
    k1: 8.4247
    k2: 25.2742
    k3: 141.9527
    ball_m: 0.4503
    input_lag_s: 0.008
    input_delay_s: 0.01
  linear:
    bandwidth_rad_s: 16.67
    input_lag_s: 0.008
    input_delay_s: 0.01
controller:
  p: 1.2
  p_diag: [3, 3, 3]
  lam: 1.5
  eps_e_m: 0.05
  eps_s: 0.2
limits:
  max_tilt_deg: 45
trajectory:
  kind: helix
  radius_m: 2
  omega_rad_s: 1
  climb_rate_m_s: 0.5
loop:
  eso_input: applied     # commanded thrust along the measured attitude
  ref_lead_s: 0.04      # feed-forward acceleration taken ahead by the attitude lag
  ramp_s: 3.0
  sample_latency_s: 0.01  # nominal age of LOCAL_POSITION_NED at arrival, until TIMESYNC measures it (measure_latency)
  velocity_blend_rad_s: 5.0  # the ESO's velocity is the position's derivative below vel noise / pos noise
  hover_thrust_tau_s: 2.0  # learn realised / modelled thrust from the ESO's z estimate (as PX4 learns MPC_THR_HOVER)
supervisor:
  duration_s: 30.0
runner:
  rate_hz: 250.0
