"""From flight logs to a vehicle config: what the gain rule and the loop need, estimated.

- :mod:`.series`: the flight as arrays on one clock (:class:`~.series.FlightSeries`), what the
  command builds from a log through the replay's readers;
- :mod:`.base`: the :class:`~.base.Estimate` (a value with its uncertainty and evidence, or a
  refusal with its reason) and what every estimator shares;
- :mod:`.estimate`: the pure estimators (hover thrust, sample latency, jitter and rate,
  position and velocity noise, mass) and the calibration of one or more logs;
- :mod:`.lag`: the thrust and attitude response lags;
- :mod:`.rule`: the config the bundled classes' gain rule gives for those estimates;
- :mod:`.report`: the text report.

Everything here is pure (no files, no clocks): ``eso_offboard/commands/calibrate.py`` reads the
logs and writes the outputs.
"""
