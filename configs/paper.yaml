# The paper's Section V (Wang & Sanyal): plant, ESO (8) and controller (23) gains, helix (24)
# Used by `eso-offboard paper`. All units SI, frames NED.
vehicle:
  mass_kg: 2.0          # M
  gravity_m_s2: 9.8     # g = (0, 0, 9.8) in NED
observer:
  kind: holder
  holder:
    alpha: 0.8
    kappa: 5.0
    k1: 10.0
    k2: 30.0
    k3: 100.0
    max_substep_s: 0.001
controller:
  p: 1.2
  p_diag: [12.0, 12.0, 12.0]   # P = diag(12, 12, 12)
  lam: 1.8                     # lambda
  eps_e_m: 1.0e-3              # regularisation of (23), see eso_offboard/core/controller.py
  eps_s: 1.0e-3
  use_disturbance_estimate: true
limits:                        # not used by the ideal plant (the force is applied exactly)
  max_tilt_deg: 35.0
trajectory:
  kind: helix                  # eta_d = (5 cos t, 5 sin t, -0.5 t)
  radius_m: 5.0
  omega_rad_s: 1.0
  climb_rate_m_s: 0.5
