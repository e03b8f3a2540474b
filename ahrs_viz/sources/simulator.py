"""The flight simulator as a real-time source: samples with the truth (``ref_q``), for ever.

The simulation runs a little ahead of the clock, a chunk at a time, and hands samples on as they
fall due. Time never goes back: when the maneuver's segments end they start again from where the
vehicle is, so a filter fed by this source keeps its state across passes.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator

from ..samples import ImuSample
from ..sensors.device import CalibrationStage
from ..sim.simulator import Simulator
from . import Source

TICK = 0.005  # s between checks of which samples are due
CHUNK_S = 0.1  # s of simulation computed at a time


class SimulatorSource(Source):
    kind = "simulator"

    def __init__(
        self,
        maneuver: str = "loop",
        rate: float = 100.0,
        ideal: bool = False,
        seed: int | None = None,
        loop: bool = True,
        *,
        profile=None,
        clock=time.monotonic,
        sleep=time.sleep,
    ) -> None:
        # Built here, not in samples(), so a bad maneuver or profile is an error before any thread starts.
        self.sim = Simulator(maneuver, rate, ideal=ideal, seed=seed, profile=profile)
        self.loop = loop
        self.clock = clock
        self.sleep = sleep
        self.samples_out = 0
        self.t_out = 0.0  # time of the last sample handed on
        self.name = self.sim.maneuver.name
        self.course: float | None = None  # course over ground of the last sample (aircraft), degrees
        # Empty until the dashboard's calibration mode saves one: then applied to every sample, as a
        # device's stage is (the demo with an uncalibrated magnetometer, --profile iron, can be calibrated).
        self.stage = CalibrationStage()

    def samples(self, stop: threading.Event) -> Iterator[ImuSample]:
        sim = self.sim
        chunk = max(1, int(round(CHUNK_S * sim.rate)))
        start = self.clock() - sim.t  # a second call carries on from where the first stopped
        buffer = None
        j = 0
        while not stop.is_set():
            if buffer is None or j >= len(buffer):
                if not self.loop and sim.passes >= 1:
                    return
                buffer = sim.run(chunk, until_pass_end=not self.loop)
                j = 0
                if len(buffer) == 0:
                    return
            wait = buffer.t[j] - (self.clock() - start)
            if wait > 1e-6:  # (a microsecond early is on time: no sleep shorter than the clock can tell)
                self.sleep(min(wait, TICK))
                continue
            self.samples_out += 1
            self.t_out = float(buffer.t[j])
            if buffer.speed is not None:  # an aircraft: its course over ground, as a GPS would give it
                vn, ve = buffer.meta["truth"]["velocity"][j, :2]
                self.course = math.degrees(math.atan2(ve, vn)) % 360.0 if math.hypot(vn, ve) >= 1.0 else None
            sample = buffer.sample(j)
            yield self.stage.apply(sample) if self.stage.calibration else sample
            j += 1

    def status(self) -> dict:
        sim = self.sim
        out = {
            "kind": self.kind,
            "name": self.name,
            "state": f"{'ideal' if sim.ideal else sim.profile.name} sensors, seed {sim.seed}: {sim.segment_label}",
            "rate_hz": sim.rate,
            "samples": self.samples_out,
            # The simulation runs up to CHUNK_S ahead: its pass may have restarted a moment early.
            "position_s": round(max(0.0, self.t_out - sim.pass_start), 1),
            "loops": sim.passes,
        }
        if sim.pass_duration is not None:
            out["duration_s"] = round(sim.pass_duration, 1)
        if self.course is not None:
            out["course_deg"] = round(self.course, 1)
        if self.stage.calibration:
            out["calibration"] = ", ".join(self.stage.active())
        return out

    def calibration_stage(self):
        return self.stage
