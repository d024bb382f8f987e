"""The test bench: everything the detector is judged on, none of the detector itself.

- :mod:`tfdaemon.sim.plant`: the vehicle and wheel plant (its own integrator, independent
  code from the observer in :mod:`tfdaemon.core.observer`), sensor models;
- :mod:`tfdaemon.sim.profiles`: torque, speed and theta profiles of a drive, and its curves;
- :mod:`tfdaemon.sim.scenario`: scenario YAML files -> validated :class:`Scenario` objects,
  the shipped library in ``tfdaemon/sim/scenarios/``;
- :mod:`tfdaemon.sim.drive`: a simulated drive -> CAN frames through the configured DBC -> logs;
- :mod:`tfdaemon.sim.evaluate`: the evaluation matrix (``tfdaemon evaluate``).

The daemon never imports this package; it depends on :mod:`tfdaemon.core` (the paper's
detector), :mod:`tfdaemon.canio` and :mod:`tfdaemon.logio` (the I/O edge), never the reverse.
"""
