# The vehicle of the recorded ArduCopter SITL flights (../shared/data/logs/ardupilot_sitl, README):
# SITL's multicopter frame `+`, flown by ArduCopter master 90700977c553 with copter.parm.
# Sources: the frame's compiled-in constants (README table: mass 3.0 kg, hover throttle out 0.39
# at 593 m / 12.09 V, prop expo 0.65, drag from refSpd 15.08 m/s at refAngle 45 deg, motor slew
# 150 /s and no motor time constant) and what tests/data/make_ardusitl_data.py measures in the
# logs (tests/data/ardusitl_logs.json):
# - thrust: ArduCopter hovers at throttle 0.364 (CTUN.ThO, the step flight's blocks 0.3639-0.3644)
#   with MOT_THST_EXPO 0.65 = the prop expo, so the linearised thrust is linear in force and the
#   thrust-to-weight is 1 / 0.364 (the mock has no battery model: SITL's 12.6 V battery against
#   the model's 12.09 V reference and ArduPilot's voltage compensation are in that figure);
# - motor lag: the slew limit takes 0 to 100 % in 6.7 ms: a 4 ms first-order lag stands for it;
# - drag: at 45 deg the horizontal thrust equals the weight, 3 * 9.80665 N, at 15.08 m/s (refSpd);
#   on the recorded circle (eso_circle_calm, 5.09 m/s) the true attitude (SIM) and acceleration
#   (SIM2) leave 6.11 N along -v (tilt 29.4 deg on average: at ANGLE_MAX most of the flight).
#   Linear plus quadratic through both points: 0.82 N s/m (SITL's momentum drag) and
#   0.075 N s^2/m^2 (its body drag); vertically the quadratic term plus 0.6 N s/m, from the
#   thrust steps (the climb's acceleration falls from 2.10 to 1.80 m/s^2 at ~1.2 m/s);
# - attitude: ArduCopter's own controller (the ArduPilot personality's AC_AttitudeControl,
#   ATC_INPUT_TC 0.15 s) plus the airframe's rate loop: roll/pitch follow the shaped target
#   within ~25 ms (SIM vs ATT.DesRoll; rate time constant 0.02 s), yaw lags it by ~0.2 s and
#   overshoots by 3.5 deg on a 30 deg step (ATC_RAT_YAW_P 0.3, refRotRate 120 deg/s): a yaw rate
#   time constant of 0.15 s gives 3.7 deg;
# - tilt: ANGLE_MAX 3000 (30 deg) in the PARM records;
# - sensor: ArduCopter's EKF runs at its 400 Hz loop and LOCAL_POSITION_NED goes out at the rate
#   eso-offboard asked (100 Hz), each stamped at its send (GCS_Common.cpp send_local_position():
#   AP_HAL::millis()): the stamps are 10 ms apart (4135 of 4178 in eso_circle_calm). In the
#   loiter_handback hover 2.4 / 6.7 / 11.5 mm and 2.7 / 3.2 / 0.6 mm/s (N / E / D std) from
#   SIM2's truth, RMS over the axes 8 mm and 2.5 mm/s (slow EKF errors, not white noise: the
#   error changes by 0.05-0.12 mm and 0.06-0.08 mm/s from one 10 ms sample to the next, where white
#   noise of that size changes by 11 mm; make_ardusitl_data.py ekf_error, the hover's last 8 s:
#   std 2.4 / 6.4 / 11.2 mm and 3.2 / 3.2 / 0.9 mm/s, 1/e correlation 1.0-1.8 s): the estimator
#   error is a Gauss-Markov process through a smoothing (vehicle.py EstimatorError) instead of
#   white noise (it was 8 mm / 2.5 mm/s white; those stay the level the class rule is given). A
#   window with its mean removed keeps part of a slow process's variance (for time constant tau
#   and length T: 1 - 2 tau/T + 2 tau^2/T^2 (1 - exp(-T/tau))): the vertical error's std is 11.2 mm
#   over the hover's 8 s and 14.7 mm over the circle's 28 s of tracking (the same EKF, another
#   flight; make_ardusitl_data.py ekf_vertical_std), which tau = 3.7 s explains (1.31x) with a
#   process std of 16.6 mm from either; each std here is the 8 s window's / 0.67, the smoothings
#   (0.10 s position, 0.09 s velocity) fit the pooled N / E sample-to-sample difference over that
#   std, and
#   tests/sitl/test_mock_fitted_to_ardupilot_logs.py measures the mock in 8 s windows; on the
#   circle the velocity matches the truth best 10 ms and the position 20 ms before the stamp:
#   latency_s 15 ms, not in the stamp (stamp_at_send). After the stamp the frames reach the
#   companion 0.4 / 1.2 / 3.6 / 6.0 / 7.6 ms (1st / 10th / 50th / 90th / 99th percentile) above
#   the lower envelope of arrival minus time_boot_ms (eso_circle_calm.eso-offboard.tlog; over the
#   whole flight median 3.1, 90th 5.4). They come in bursts (frames less than 1 ms apart) on a
#   ~6 ms grid, on both SITL links (the recorder's 50 Hz LOCAL_POSITION_NED arrive 17.6 or 23.3 ms
#   apart, 3 or 4 periods; the companion's 100 Hz ones 5.9 / 11.5 / 12.5 ms, 10th / 50th / 90th
#   percentile, a period-3 sawtooth in their delay): HAL_SITL's Scheduler.cpp _run_io_procs
#   runs each UARTDriver's _timer_tick, which writes the port's bytes to the socket, so every
#   frame waits for the next run, on average half a period (io_period_s 6.0 ms: the companion
#   link's burst intervals 6.04 ms on average, the recorder's 5.88; io_jitter_s 0.64 ms: a uniform
#   +-0.64 ms per run gives their 0.52 ms standard deviation, make_ardusitl_data.py
#   link_timing). The TIMESYNC round trips (45: 0.66 ms
#   shortest, 1.07 / 4.16 / 5.79 ms) are that wait plus ArduCopter's main loop (receive_loop_s
#   2.5 ms, 400 Hz: GCS update_receive reads and answers it) plus the processing on both sides
#   (reply_delay_s 0.5 ms: the shortest round trip). Before: every frame at once and 0-6 ms of iid
#   send jitter on LOCAL_POSITION_NED only, round trips 0 ms (the mock's 30 s circle: median 2.9,
#   90th 5.4 above the envelope);
# - clock: SITL's boot clock ran 156 ppm slow against the companion's (the drift of the TIMESYNC
#   offsets, make_ardusitl_data.py sample_ages; the envelope above drifts 183 ppm; SIM2.ASpdU,
#   the achieved speed-up, is not 1);
# - TIMESYNC: ArduCopter answers with the port's receive-time constraint (GCS_Common.cpp
#   timesync_receive_timestamp_ns), which SITL's UARTDriver.cpp receive_time_constraint_us puts
#   86 us a byte (10 bits at SERIAL0_BAUD 115200) before its read of the bytes, for the
#   TIMESYNC's 30 and all behind it: 2.6 ms, plus 4.4 ms for each 51-byte SET_ATTITUDE_TARGET.
#   On the samples' clock (their envelope) the log's tc1 reads 0.9-9.2 ms (median 5.0) before
#   eso-offboard sent the request, and the replies of the shortest round trips (0.7-1.3 ms),
#   whose offsets eso-offboard keeps, arrive 5.6-7.0 ms after the moment tc1 names. So on the
#   clock eso-offboard measures the samples arrive *before* their time_boot_ms: ages -7.2 / -4.7
#   / -2.0 / +0.6 / +2.5 ms (percentiles as above). timesync_behind_s 5.1 ms plus up to 1.5 (6.1
#   before the io runs, whose round trips shift the offset) puts the mock's median age at the
#   log's (-2.0 ms) on the log code's circle, seed 1; 55 % of the log's samples and 59-67 % of the
#   mock's (seeds 1-4; 65 % before) arrive before their stamp by more than the clock's error
#   (half the kept round trip + 1 ms; kept round trip 1.07 ms in the log, 0.6-1.0 on the mock,
#   0 before);
# - home: the SITL command line's -35.363261, 149.165230, 584 m.
name: ardusitl3kg
mass_kg: 3.0
gravity_m_s2: 9.80665
thrust_to_weight: 2.7473
motor_quadratic_factor: 0.65
thrust_time_constant_s: 0.004
drag_linear_n_s_m: [0.82, 0.82, 0.6]
drag_quadratic_n_s2_m2: [0.075, 0.075, 0.075]
attitude_time_constant_s: 0.05
attitude_rate_limit_deg_s: 360.0
rate_time_constant_s: 0.02
yaw_rate_time_constant_s: 0.15
tilt_limit_deg: 30.0
clock_drift_ppm: -156.0
home_lat_deg: -35.363261
home_lon_deg: 149.16523
home_alt_m: 584.0
sensor:
  rate_hz: 100.0
  pos_noise_m: 0.008  # the noise level stated (the class rule's input); not drawn: pos_error_m below
  vel_noise_m_s: 0.0025
  pos_error_m: [0.0035, 0.0095, 0.0166]
  vel_error_m_s: [0.0047, 0.0047, 0.0013]
  pos_error_time_constant_s: 3.7
  pos_error_smoothing_s: 0.10
  vel_error_time_constant_s: 3.7
  vel_error_smoothing_s: 0.09
  latency_s: 0.015
  latency_jitter_s: 0.0
  stamp_at_send: true
  send_jitter_s: 0.0
  io_period_s: 0.006
  io_jitter_s: 0.00064
  receive_loop_s: 0.0025
  reply_delay_s: 0.0005
  timesync_behind_s: 0.0051
  timesync_behind_jitter_s: 0.0015
disturbance: none
