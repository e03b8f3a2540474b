"""A device's lines into calibrated samples: its protocol's decoder, then the calibration stage.

The live serial source and the replay of a recording both read through a :class:`Device`, so a
recording decodes to exactly the samples the live session fused.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import rotation as rot
from ..samples import ImuSample
from . import profiles
from .calibration import Calibration, MagCalibration, RestBiasLearner
from .clock import clock_for
from .protocols import LineResult, decoder_for
from .protocols.raw import RawDecoder


class CalibrationStage:
    """Between the decoder and the fusion (never inside a filter), from the device profile, in order:

    1. the profile's calibrations (:class:`~.calibration.Calibration`: gyro bias, accelerometer bias
       and scale, magnetometer hard and soft iron; docs/calibration.md), on the decoder's output in
       the board's axes. Without a hard/soft iron, the sketch's magnetometer min/max
       (``magnetometer.min``/``max``, raw counts on the chip's axes) stand in, as the equivalent
       hard iron and diagonal soft iron (the sketch's Compass_Heading scaling, in µT: det S = 1) —
       except where the firmware applies them itself (pololu, razor);
    2. with ``learn_gyro_bias``, the gyro bias learnt live at rest (:class:`~.calibration.
       RestBiasLearner`, on what step 1 leaves: with a temperature model in the profile, only the
       offset at the reference temperature is learnt, the slope keeps applying);
    3. the mounting (the board in the vehicle): gyro, accelerometer, magnetometer and the device's
       own attitude turned into the vehicle's FRD frame.
    """

    def __init__(
        self,
        profile=None,
        *,
        mag_sign=(1.0, 1.0, 1.0),
        mag_gain=1.0,
        mag_on_device: bool = False,
        learn_gyro_bias: bool = False,
    ) -> None:
        self.calibration = Calibration()
        self.mounting = None
        self.learner = RestBiasLearner() if learn_gyro_bias else None
        if profile is None:
            return
        cal = profile.calibration()
        m = profile.magnetometer
        if cal.mag is None and m.min is not None and not mag_on_device:
            lo, hi = np.asarray(m.min, dtype=float), np.asarray(m.max, dtype=float)
            r = np.asarray(mag_gain, dtype=float) * (hi - lo) / 2.0
            rbar = float(np.prod(r) ** (1.0 / 3.0))
            h = np.asarray(mag_sign) * mag_gain * (hi + lo) / 2.0
            cal = dataclasses.replace(
                cal,
                mag=MagCalibration(
                    tuple(h), tuple(map(tuple, np.diag(rbar / r))), field=rbar, method="minmax (profile)"
                ),
            )
        self.calibration = cal
        M = rot.axis_remap_matrix(profile.mounting)
        if not np.allclose(M, np.eye(3)):
            self.mounting = M

    @classmethod
    def for_decoder(cls, decoder, profile=None, learn_gyro_bias: bool = False) -> CalibrationStage:
        """The stage for ``decoder``'s output (its magnetometer's sign and units)."""
        units = getattr(decoder, "units", None)
        if units is not None:
            return cls(
                profile,
                mag_sign=units.mag_sign,
                mag_gain=units.mag_gain,
                mag_on_device=decoder.mag_calibrated_on_device,
                learn_gyro_bias=learn_gyro_bias,
            )
        return cls(profile, mag_on_device=decoder.mag_calibrated_on_device, learn_gyro_bias=learn_gyro_bias)

    @classmethod
    def of(cls, calibration: Calibration) -> CalibrationStage:
        """A stage that applies ``calibration`` alone (files already in body axes: CSV, BROAD)."""
        stage = cls()
        stage.calibration = calibration
        return stage

    @property
    def calibrating(self) -> bool:
        """True while the gyro bias is being measured in a still period."""
        return self.learner is not None and self.learner.calibrating

    @property
    def learnt_gyro_bias(self):
        """The bias learnt at rest (rad/s, board axes, on top of the profile's), or None."""
        return None if self.learner is None else self.learner.bias

    def active(self) -> list[str]:
        out = self.calibration.active()
        if self.learner is not None:
            b = self.learner.bias
            out.append(
                "gyro bias at rest"
                + (
                    ""
                    if b is None
                    else f" ({np.degrees(np.linalg.norm(b)):.2f} °/s, {self.learner.bias_rest_s:.0f} s still)"
                )
            )
        return out + (["mounting"] if self.mounting is not None else [])

    def apply(self, s: ImuSample) -> ImuSample:
        if self.calibration:
            s = self.calibration.apply(s)
        if self.learner is not None and s.gyr is not None:
            if s.acc is not None:
                self.learner.feed(s.t, s.gyr, s.acc, s.speed)
            if self.learner.bias is not None:
                s = s._replace(gyr=s.gyr - self.learner.bias)
        M = self.mounting
        if M is None:
            return s
        return s._replace(
            gyr=None if s.gyr is None else M @ s.gyr,
            acc=None if s.acc is None else M @ s.acc,
            mag=None if s.mag is None else M @ s.mag,
            device_q=None if s.device_q is None else rot.remap_attitude(s.device_q, M),
        )

    def apply_run(self, t, gyr, acc, mag, temp):
        """:meth:`apply` for a run of samples with every part but the attitude: ``t`` (n,), ``gyr``,
        ``acc``, ``mag`` (n, 3), ``temp`` (n,, NaN: none). Returns ``(gyr, acc, mag)`` bit for bit as
        :meth:`apply` gives them row by row: the products are numpy's row-by-row matrix-vector ones
        (``matmul`` over a stack of rows), not a matrix product, whose sums may round differently."""
        cal = self.calibration
        if cal.gyro is not None:
            has_temp = np.isfinite(temp)
            b = cal.gyro.bias_at(np.where(has_temp, temp, np.nan))  # rows without a temperature get ``bias``
            gyr = np.asarray(gyr, dtype=float) - np.where(has_temp[:, None], b, np.array(cal.gyro.bias))
        if cal.accel is not None:
            acc = cal.accel.apply(acc)
        if cal.mag is not None:
            x = np.ascontiguousarray(np.asarray(mag, dtype=float) - cal.mag.h)
            mag = np.matmul(x[:, None, :], cal.mag.S.T)[:, 0, :]
        if self.learner is not None:
            gyr = self.learner.feed_run(t, gyr, acc)
        M = self.mounting
        if M is None:
            return gyr, acc, mag
        return tuple(np.matmul(M, np.ascontiguousarray(v)[:, :, None])[:, :, 0] for v in (gyr, acc, mag))


class Device:
    """``protocol`` read with ``profile``. ``explicit``: the user chose the profile; otherwise a raw
    device's identification line (``board=NAME``) may switch to the board's shipped profile.
    ``calibrated=False`` leaves out the calibration stage (what ``ahrs-viz calibrate`` fits from);
    ``learn_gyro_bias`` (default on) learns the gyro bias live at rest in the stage."""

    def __init__(
        self,
        protocol: str,
        profile=None,
        *,
        explicit: bool = True,
        calibrated: bool = True,
        learn_gyro_bias: bool = True,
    ) -> None:
        self.protocol = protocol
        self.explicit = explicit
        self.calibrated = calibrated
        self.learn_gyro_bias = learn_gyro_bias
        self.decoder = decoder_for(protocol, profile)
        self.profile = profile
        self.calibration = self._stage()
        self.clock = clock_for(self.decoder, profile)
        self._resets = 0
        self._gap_hint = False
        self.note = ""

    def _stage(self) -> CalibrationStage:
        if not self.calibrated:
            return CalibrationStage.for_decoder(self.decoder, None)
        return CalibrationStage.for_decoder(self.decoder, self.profile, learn_gyro_bias=self.learn_gyro_bias)

    def feed(self, line: bytes, t_host: float) -> LineResult:
        r = self.decoder.feed(line, t_host)
        announced = getattr(self.decoder, "announced", None)
        if announced and r.sample is None and r.bad is None:
            self._check_announced(announced)
        if r.sample is not None:
            # the device's time (sensors/clock.py); a reset banner since the last sample is a gap
            resets = getattr(self.decoder, "resets", 0)
            t, gap = self.clock.stamp(t_host, r.sample.t, gap=resets != self._resets or self._gap_hint)
            self._resets, self._gap_hint = resets, False
            r = r._replace(sample=self.calibration.apply(r.sample._replace(t=t, gap=gap)))
        return r

    def mark_gap(self) -> None:
        """The port was gone (a reconnection): the next sample comes after a gap. Only a fixed-loop
        clock needs telling; a device clock shows its own gaps (and a recording's bulk rows are raw)."""
        if self.clock.kind == "loop":
            self._gap_hint = True

    def feed_rows(self, values: np.ndarray):
        """:meth:`feed` for a run of lines its decoder's ``bulk_values`` read (raw: no identification
        line among them, so the profile stays): ``(t, gyr, acc, mag, temp, gap)`` arrays of the
        calibrated samples, temp NaN where none, gap True where a gap comes before the sample."""
        decoder = self.decoder
        if not isinstance(decoder, RawDecoder):  # (the one decoder whose lines are read in bulk)
            raise TypeError(f"the {decoder.name} decoder reads line by line, not in bulk rows")
        t, gyr, acc, mag, temp = decoder.decode_rows(values)
        gyr, acc, mag = self.calibration.apply_run(t, gyr, acc, mag, temp)
        return t, gyr, acc, mag, temp, self.clock.stamp_rows(t)

    def _check_announced(self, announced: dict) -> None:
        board = announced.get("board")
        current = self.profile.name if self.profile is not None else None
        if self.explicit:
            if board and board != current:
                self.note = f"the device says board={board}; reading it with profile {current or '(none: SI)'}"
            return
        if board == current or (board is None and current is None):
            return
        if board is not None and board not in profiles.shipped_names():
            self.note = f"the device says board={board}, which is not a shipped profile: give --config"
            return
        self.profile = None if board is None else profiles.shipped_profile(board)
        if isinstance(self.decoder, RawDecoder):  # (the one decoder that announces its board)
            self.decoder.set_profile(self.profile)
        self.calibration = self._stage()
        self.note = f"profile {board} (from the device)" if board else "SI values (from the device)"

    def status(self) -> dict:
        d = self.decoder
        out = {
            "protocol": self.protocol,
            "profile": self.profile.name if self.profile is not None else "",
            "samples": d.samples,
            "lines": d.lines,
            "bad_lines": d.bad,
            "nan_lines": d.nan_lines,
            "last_bad_reason": d.last_reason or "",
        }
        for key in ("resets", "offsets", "offsets_from"):
            if key in d.counters():
                out[key] = d.counters()[key]
        out["clock"] = "device clock" if self.clock.kind == "device" else "sample count × fitted loop period"
        out["device_rate_hz"] = self.clock.rate_hz()
        out["host_jitter_ms"] = self.clock.status.jitter_ms()
        out["gaps"] = self.clock.status.gaps
        out["calibration"] = ", ".join(self.calibration.active()) or "none"
        out["calibrating"] = self.calibration.calibrating
        if self.note:
            out["note"] = self.note
        return out
