"""The flight simulator: truth for tests and the default demo.

- :func:`simulate` runs a maneuver (``configs/maneuvers/*.yaml``) through the seed's rigid-body
  equations (chapter 2) and the sensor error models of its Table 1 (``configs/sensors/``) and
  returns :class:`~ahrs_viz.samples.ImuData` with the true attitude as ``ref_q``.
- :class:`Simulator` is the same, run piece by piece (the real-time source uses it).
- :func:`maneuver_names` lists the shipped maneuvers. See docs/simulator.md.
"""

from .maneuvers import load_maneuver, maneuver_names
from .sensors import SensorProfile, load_profile, profile_names
from .simulator import Simulator, simulate

__all__ = ["SensorProfile", "Simulator", "load_maneuver", "load_profile", "maneuver_names", "profile_names", "simulate"]
