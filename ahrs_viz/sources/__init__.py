"""Sources of samples: replay of a file, the simulator, serial devices.

A source yields :class:`ahrs_viz.samples.ImuSample` in real time from :meth:`Source.samples`
until its stop event is set, and reports what it knows of itself in :meth:`Source.status`.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator

from ..samples import ImuSample


class Source:
    kind: str = ""
    # whether a calibration set on its calibration_stage() applies to the samples from then on (a
    # device, the simulator), or the samples were calibrated beforehand (a file's replay)
    calibrates_live: bool = True

    def samples(self, stop: threading.Event) -> Iterator[ImuSample]:
        raise NotImplementedError

    def status(self) -> dict:
        """Plain facts for the status panel: kind, name, and whatever the source counts."""
        return {"kind": self.kind}

    def calibration_stage(self):
        """The :class:`~ahrs_viz.sensors.device.CalibrationStage` its samples went through, or None
        (what a calibration made from them is composed with)."""
        return None

    def close(self) -> None:
        """Release what the source holds (ports, files). Safe to call twice."""
