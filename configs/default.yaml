# Flight defaults for a 2 kg quadrotor (thrust-to-weight 2, attitude loop ~0.1 s)
# Thrust-to-weight 2 (hover thrust 0.5), attitude loop ~0.1 s, tilt limit 35 deg, position
# estimate 50 Hz with 1 cm / 5 cm/s noise: the mock's realistic profile. The paper's gains
# (configs/paper.yaml) assume the force is applied instantly and measured exactly; on this vehicle
# they oscillate (the attitude lag) and amplify the sensor noise. Every change below was chosen by
# a measured comparison: see docs/runner.md and tests/test_flight_quality.py.
vehicle:
  mass_kg: 2.0
  hover_thrust: 0.5
  thrust_min: 0.05
  thrust_max: 1.0
observer:
  kind: holder
  holder:
    alpha: 0.8
    kappa: 5.0
    k1: 5.0      # paper 10
    k2: 15.0     # paper 30
    k3: 50.0     # paper 100: half the disturbance gain, less sensor noise in sigma^
controller:
  p: 1.2
  p_diag: [3.0, 3.0, 3.0]   # paper 12: softer, stable with a 0.1 s attitude lag
  lam: 1.5                  # paper 1.8
limits:
  max_tilt_deg: 35.0
trajectory:
  kind: helix
loop:
  eso_input: applied   # commanded thrust along the measured attitude
  ref_lead_s: 0.1      # feed-forward acceleration 0.1 s ahead (the attitude time constant)
  ramp_s: 3.0
supervisor:
  duration_s: 30.0     # tracking time, ramp included; the helix climbs 0.5 m/s
runner:
  rate_hz: 250.0
