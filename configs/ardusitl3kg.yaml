# Vehicle-class config for the recorded ArduCopter SITL 3 kg quad `+` (mock: ardusitl3kg):
# sitl/eso_offboard_sitl/profiles/ardusitl3kg.yaml has the numbers and their sources (mass 3 kg,
# hover throttle 0.364 = 1 / thrust-to-weight 2.747, no motor lag but a 150 /s slew: 4 ms,
# LOCAL_POSITION_NED at 100 Hz, 18 ms late on average: 15 ms before its stamp and 0-6 ms after
# it, 8 mm / 2.5 mm/s from the truth, ANGLE_MAX 30 deg).
# The observer gains follow the rule in eso_offboard/core/observer.py gains_for_loop
# (docs/robustness.md): base gains 5 / 15 / 50 (kappa 5, alpha 0.8) time-scaled so that the linear
# bandwidth inside the ball r0 = 0.0355 m (the residual's noise scale sqrt(3) (pos noise + kappa
# vel noise), observer.ball_for_noise) is 1.5 / tau_u, tau_u = motor lag + latency + 20 ms margin
# + half the 10 ms sample period = 47 ms; the ESO input models the motor lag and the nominal
# latency. The linear-ESO baseline gets 1.6 / tau_u (the 2 kg class's factor: this class has no
# sweep of its own in scripts/benchmarks/linear_eso_sweep.py) and the same input model.
# Controller and loop as the 2 kg class (configs/quad2kg.yaml); the tilt within ANGLE_MAX.
vehicle:
  mass_kg: 3
  hover_thrust: 0.3640
  thrust_min: 0.05
  thrust_max: 1.0
observer:
  kind: holder
  holder:
    alpha: 0.8
    kappa: 5.0
    k1: 5.1767
    k2: 15.5302
    k3: 53.5973
    ball_m: 0.03551
    input_lag_s: 0.004
    input_delay_s: 0.018
  linear:
    bandwidth_rad_s: 34.04
    input_lag_s: 0.004
    input_delay_s: 0.018
controller:
  p: 1.2
  p_diag: [3, 3, 3]
  lam: 1.8
  eps_e_m: 0.05
  eps_s: 0.2
limits:
  max_tilt_deg: 30
trajectory:
  kind: helix
  radius_m: 5
  omega_rad_s: 1
  climb_rate_m_s: 0.5
loop:
  eso_input: applied     # commanded thrust along the measured attitude
  ref_lead_s: 0.1      # feed-forward acceleration taken ahead by the attitude lag
  ramp_s: 3.0
  sample_latency_s: 0.018  # nominal age of LOCAL_POSITION_NED at arrival, until TIMESYNC measures it (measure_latency)
  velocity_blend_rad_s: 0.3125  # the ESO's velocity is the position's derivative below vel noise / pos noise
  hover_thrust_tau_s: 2.0  # learn realised / modelled thrust from the ESO's z estimate (as PX4 learns MPC_THR_HOVER)
supervisor:
  duration_s: 30.0
runner:
  rate_hz: 250.0
