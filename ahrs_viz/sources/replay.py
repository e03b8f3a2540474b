"""Replay a file (any supported format) in real time, looping."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..samples import ImuData, ImuSample
from . import Source

TICK = 0.005  # s between checks of which samples are due


class ReplaySource(Source):
    kind = "replay"
    calibrates_live = False  # the file was calibrated when it was read

    def __init__(
        self,
        data: ImuData,
        *,
        name: str | None = None,
        speed: float = 1.0,
        loop: bool = True,
        clock=time.monotonic,
        sleep=time.sleep,
    ) -> None:
        if len(data) == 0:
            raise ValueError("nothing to replay: no samples")
        self.data = data
        self.name = name or Path(str(data.meta.get("path", "data"))).name
        self.speed = float(speed)
        self.loop = loop
        self.clock = clock
        self.sleep = sleep
        self.loops = 0
        self.index = 0

    def samples(self, stop: threading.Event) -> Iterator[ImuSample]:
        d = self.data
        t = d.t - d.t[0]
        n = len(d)
        while not stop.is_set():
            start = self.clock()
            i = 0
            while i < n and not stop.is_set():
                due = int(np.searchsorted(t, (self.clock() - start) * self.speed, side="right"))
                if due <= i:
                    self.sleep(TICK)
                    continue
                for j in range(i, min(due, n)):
                    self.index = j
                    yield d.sample(j)
                i = due
            if not self.loop:
                return
            self.loops += 1

    def calibration_stage(self):
        return self.data.meta.get("calibration_stage")

    def status(self) -> dict:
        d = self.data
        gps = {}
        if d.meta.get("gps_course_deg") is not None:  # a GPS file beside it (ahrs_viz.sensors.gps.attach_track)
            c = float(d.meta["gps_course_deg"][self.index])
            v = None if d.speed is None or not np.isfinite(d.speed[self.index]) else float(d.speed[self.index])
            gps = {
                "gps_state": f"{Path(d.meta['gps']['path']).name} ({d.meta['gps']['aligned']})",
                "gps_fixes": d.meta["gps"]["fixes"],
                "gps_bad_lines": d.meta["gps"]["bad_lines"],
                "course_deg": c if np.isfinite(c) else None,
                "speed_mps": v,
            }
        return {
            "kind": self.kind,
            "name": self.name,
            "format": d.meta.get("format", ""),
            "file_rate_hz": round(d.sample_rate, 1),
            "position_s": round(float(d.t[self.index] - d.t[0]), 1),
            "duration_s": round(d.duration, 1),
            "loops": self.loops,
            "bad_lines": int(d.meta.get("bad_lines", 0)),
            **({"calibration": ", ".join(d.meta["calibration"]) or "none"} if "calibration" in d.meta else {}),
            **gps,
        }
