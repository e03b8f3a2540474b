"""The ahrs-viz recording format: every line a device sent, with its host receive time.

A recording is line-oriented ASCII text. A header of ``# key: value`` lines comes first::

    # ahrs-viz recording v1
    # protocol: pololu
    # profile: minimu9-v2
    # port: /dev/ttyACM0
    # baud: 115200
    # start: 2026-12-13T09:47:17.123456+00:00
    # profile_data: {"name": "minimu9-v2", ...}      (optional: the profile as JSON)

then one entry per line: ``<t> <kind> <payload>``, where ``t`` is the host receive time in seconds
since ``start`` (monotonic clock, microseconds), and ``kind`` is

- ``L``: a line received from the device and accepted by the decoder;
- ``B``: a line received and rejected by the decoder (kept all the same: nothing is lost);
- ``E``: an event of the host, not a device line (``connected``, ``disconnected: ...``, ``gap``).

The payload is the line exactly as received, without its CR/LF: printable ASCII stays as is, a
backslash is written ``\\\\`` and every other byte ``\\xHH``, so the file is lossless for any bytes.
Appending costs one short write; the writer flushes at least every 0.25 s. A file cut off mid-line
(a crash, a full disk) still opens up to its last whole line, with a warning naming where.
"""

from __future__ import annotations

import datetime as _dt
import functools
import json
import re
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..errors import FormatError, UserError
from ..samples import ImuData, ImuSample

if TYPE_CHECKING:  # (the decoding imports them when it runs)
    from ..sensors.device import Device
    from ..sensors.profiles import DeviceProfile

MAGIC = "# ahrs-viz recording"
VERSION = 1
KINDS = ("L", "B", "E")
# s: a killed process loses at most this much (plus what the OS had not handed over yet); the
# promise is 0.5 s, so the writer flushes twice as often
FLUSH_INTERVAL = 0.25

_PRINTABLE = bytes(range(0x20, 0x7F))
_ESCAPE = {b: (chr(b) if b in _PRINTABLE and b != 0x5C else f"\\x{b:02x}") for b in range(256)}
_ESCAPE[0x5C] = "\\\\"
_UNESCAPE = re.compile(rb"\\(\\|x[0-9a-fA-F]{2})")


def escape(line: bytes) -> str:
    """Bytes -> one line of printable ASCII (lossless)."""
    return "".join(_ESCAPE[b] for b in line)


def unescape(text: bytes) -> bytes:
    def sub(m: re.Match) -> bytes:
        g = m.group(1)
        return b"\\" if g == b"\\" else bytes([int(g[1:], 16)])

    return _UNESCAPE.sub(sub, text)


class Entry(NamedTuple):
    t: float  # s since the recording's start
    kind: str  # L, B or E
    payload: bytes  # the device line (L, B) or the event text (E)


_KIND = {k.encode(): k for k in KINDS}
_entry = functools.partial(tuple.__new__, Entry)  # Entry(t, kind, payload) without the Python-level __new__


@dataclass
class Recording:
    path: Path
    header: dict
    entries: list[Entry]
    warnings: list[str] = field(default_factory=list)

    @property
    def protocol(self) -> str:
        return self.header.get("protocol", "")

    def device_lines(self) -> Iterator[Entry]:
        return (e for e in self.entries if e.kind in ("L", "B"))


def header_text(header: dict) -> str:
    """The first lines of a recording: the format line, then ``# key: value`` for each header key."""
    lines = [f"{MAGIC} v{VERSION}"] + [f"# {k}: {escape(str(v).encode())}" for k, v in header.items()]
    return "\n".join(lines) + "\n"


def entry_text(t: float, kind: str, payload: bytes) -> str:
    """One entry line (``t`` already relative to the recording's start)."""
    return f"{t:.6f} {kind} {escape(payload)}\n"


class RecordingWriter:
    """Appends entries to a recording; flushes at least every ``flush_interval`` seconds.

    ``t`` passed to the write methods is on the host's monotonic clock (``time.monotonic()``); the
    file stores it relative to the moment the writer opened.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        protocol: str,
        profile: str | None = None,
        profile_data: dict | None = None,
        port: str | None = None,
        baud: int | None = None,
        extra: dict | None = None,
        flush_interval: float = FLUSH_INTERVAL,
        clock: Callable[[], float] = time.monotonic,
        t0: float | None = None,
    ) -> None:
        self.path = Path(path)
        self.clock = clock
        self.flush_interval = flush_interval
        self.t0 = clock() if t0 is None else t0  # the moment the entries' times count from
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._f = open(self.path, "x", encoding="ascii", newline="\n")
        except FileExistsError:
            raise UserError(f"{self.path}: recording exists already; choose another --record name") from None
        except OSError as e:
            raise UserError(f"{self.path}: cannot create the recording ({_why(e)})") from None
        header = {
            "protocol": protocol,
            "profile": profile or "",
            "port": port or "",
            "baud": "" if baud is None else str(baud),
            "start": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="microseconds"),
        }
        header.update({k: str(v) for k, v in (extra or {}).items()})
        if profile_data is not None:
            header["profile_data"] = json.dumps(profile_data, separators=(",", ":"), sort_keys=True)
        try:
            self._f.write(header_text(header))
            self._f.flush()
        except OSError as e:  # a disk full already: no empty file left behind, one line said
            try:
                self._f.close()
            except OSError:
                pass
            self.path.unlink(missing_ok=True)
            raise UserError(f"{self.path}: cannot write the recording ({_why(e)})") from None
        self._last_flush = clock()
        self.entries = 0
        self.bytes_written = self._f.tell()

    def write_line(self, t: float, line: bytes, bad: bool = False) -> None:
        self._write(t, "B" if bad else "L", line)

    def write_event(self, t: float, text: str) -> None:
        self._write(t, "E", text.encode("utf-8", "replace"))

    def _write(self, t: float, kind: str, payload: bytes) -> None:
        s = entry_text(t - self.t0, kind, payload)
        self._f.write(s)
        self.entries += 1
        self.bytes_written += len(s)
        self.maybe_flush()

    def maybe_flush(self, now: float | None = None) -> None:
        """Flush when the last flush is ``flush_interval`` old; call it also when no line arrives."""
        now = self.clock() if now is None else now
        if now - self._last_flush >= self.flush_interval:
            self.flush()

    def flush(self) -> None:
        self._f.flush()
        self._last_flush = self.clock()

    def close(self) -> None:
        if not self._f.closed:
            self._f.flush()
            self._f.close()

    @property
    def closed(self) -> bool:
        return self._f.closed

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _why(e: OSError) -> str:
    import errno

    return {
        errno.ENOSPC: "the disk is full",
        errno.EROFS: "the file system is read-only",
        errno.EDQUOT: "the disk quota is used up",
        errno.EACCES: "permission denied",
        errno.EIO: "an I/O error (the disk or stick went away?)",
    }.get(e.errno or 0, e.strerror or str(e))


def recording_stopped(path: str | Path, e: OSError) -> str:
    """The message for a recording that a write error ended (disk full, read-only, gone)."""
    return f"recording stopped: {path}: {_why(e)}; what was written before is kept"


def looks_like_recording(path: str | Path) -> bool:
    with open(path, "rb") as f:
        return f.read(len(MAGIC)) == MAGIC.encode()


def read_recording(path: str | Path) -> Recording:
    """Read a recording's header and entries. Damage is skipped with a warning naming the line."""
    from ..limits import MAX_RECORDING_BYTES

    path = Path(path)
    try:
        if path.stat().st_size > MAX_RECORDING_BYTES:
            raise FormatError(
                f"{path}: {path.stat().st_size} bytes, more than the {MAX_RECORDING_BYTES} ahrs-viz "
                "reads as one recording"
            )
        data = path.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except OSError as e:
        raise UserError(f"{path}: cannot read ({e.strerror or e})") from None
    lines = data.split(b"\n")
    first = lines[0].decode("ascii", "replace").strip() if lines else ""
    if not first.startswith(MAGIC):
        raise FormatError(f"{path}:1: not an ahrs-viz recording (first line {first[:40]!r})")
    version = first[len(MAGIC) :].strip()
    if version != f"v{VERSION}":
        raise FormatError(
            f"{path}:1: recording format {version or '?'} is not supported (this ahrs-viz reads v{VERSION})"
        )
    warnings: list[str] = []
    # The split leaves an empty last element when the file ends with a newline; anything else
    # there is a line the writer never finished.
    tail = lines.pop()
    header: dict[str, str] = {}
    entries: list[Entry] = []
    bad = 0
    for lineno, raw in enumerate(lines[1:], start=2):
        raw = raw.rstrip(b"\r")
        if raw.startswith(b"#"):
            if entries:
                continue  # a comment after the data: allowed, ignored
            key, sep, value = raw[1:].partition(b":")
            if sep:
                header[key.strip().decode("ascii", "replace")] = unescape(value.strip()).decode("utf-8", "replace")
            continue
        if not raw:
            continue
        parts = raw.split(b" ", 2)
        try:
            t = float(parts[0])
            kind = _KIND[parts[1]]
        except (ValueError, IndexError, KeyError):
            bad += 1
            if bad <= 20:
                warnings.append(f"{path}:{lineno}: skipped a damaged entry")
            continue
        payload = parts[2] if len(parts) > 2 else b""
        entries.append(_entry((t, kind, unescape(payload) if b"\\" in payload else payload)))  # no escape: as is
    if tail:
        last = len(lines) + 1
        warnings.append(f"{path}:{last}: the file ends mid-line (cut off); read up to line {last - 1}")
    if bad > 20:
        warnings.append(f"{path}: {bad} damaged entries skipped in all")
    return Recording(path, header, entries, warnings)


def recording_device(rec: Recording, config: DeviceProfile | None = None, calibrated: bool = True) -> Device:
    """The :class:`~ahrs_viz.sensors.device.Device` that decodes ``rec``: its header's protocol, with
    ``config`` (a device profile) or else the profile stored in the header."""
    from ..sensors.device import Device
    from ..sensors.protocols import DECODERS

    if not rec.protocol:
        raise FormatError(f"{rec.path}: the header names no protocol")
    if rec.protocol not in DECODERS:
        raise FormatError(
            f"{rec.path}: protocol {rec.protocol!r} is not one this ahrs-viz reads ({', '.join(DECODERS)})"
        )
    profile = config
    if profile is None and rec.header.get("profile_data"):
        from ..config import MAX_DEPTH, MAX_YAML_BYTES, nesting
        from ..sensors import profiles

        text = rec.header["profile_data"]
        if len(text) > MAX_YAML_BYTES:
            raise FormatError(
                f"{rec.path}: profile_data in the header is {len(text)} characters (at most {MAX_YAML_BYTES})"
            )
        try:
            data = json.loads(text)
        except (ValueError, RecursionError) as e:
            raise FormatError(f"{rec.path}: profile_data in the header is not JSON ({str(e)[:200]})") from None
        if nesting(data) > MAX_DEPTH:
            raise FormatError(f"{rec.path}: profile_data in the header is nested deeper than {MAX_DEPTH} levels")
        profile = profiles.profile_from_dict(data, source=f"{rec.path} (header profile_data)")
    return Device(rec.protocol, profile, explicit=profile is not None, calibrated=calibrated)


def _reconnections(rec: Recording) -> set[int]:
    """Indices (among the device lines) of the first line after each ``connected`` event that
    follows some device line: where the live source told its device of a gap."""
    out, n = set(), 0
    for e in rec.entries:
        if e.kind == "E":
            if n and e.payload.startswith(b"connected "):
                out.add(n)
        else:
            n += 1
    return out


def load_recording(
    path: str | Path, config: DeviceProfile | None = None, calibrated: bool = True, bulk: bool = True
) -> ImuData:
    """Decode a recording into :class:`ImuData` with the decoder its header names.

    ``config`` is a device profile that overrides the one stored in the recording. The lines go
    through the same decoder and calibration stage as live (:class:`ahrs_viz.sensors.device.Device`),
    so the samples are the ones the live session fused; ``calibrated=False`` leaves out the
    calibration stage (the decoder's own output, which calibrations are fitted from).

    ``bulk``: where the decoder has a bulk path (raw), runs of lines in its plain form are decoded
    and calibrated as arrays (:meth:`Device.feed_rows`) and every other line (identification,
    comments, damage, nan) goes through :meth:`Device.feed` in its place, so the result is the same
    to the bit as ``bulk=False``, which feeds every line (tests/test_recording_bulk.py).
    """
    rec = read_recording(path)
    device = recording_device(rec, config, calibrated)
    decoder = device.decoder
    lines = list(rec.device_lines())
    reconnected = _reconnections(rec)  # indices into lines: the first line after each reconnection
    ok = values = None
    if bulk and hasattr(decoder, "bulk_values"):
        ok, values = decoder.bulk_values([e.payload for e in lines])
    parts = []  # (t, gyr, acc, mag, temp) arrays in the file's order
    samples: list[ImuSample] = []  # the per-line samples not stacked into parts yet
    t_host = []  # each sample's host receive time: what a GPS recording beside it is timed by
    bad_at = []  # (index of the next sample, why) of each line the decoder rejected (a replay marks them)
    n = 0

    def stack() -> None:
        if samples:
            d = ImuData.from_samples(samples)
            nan3 = np.full((len(d), 3), np.nan)
            parts.append(
                (
                    d.t,
                    d.gyr,
                    d.acc,
                    nan3 if d.mag is None else d.mag,
                    np.full(len(d), np.nan) if d.temp is None else d.temp,
                    d.mag is not None,
                    d.temp is not None,
                    np.zeros(len(d), dtype=bool) if d.gap is None else d.gap,
                )
            )
            samples.clear()

    def feed(i: int, e: Entry) -> None:
        nonlocal n
        if i in reconnected:
            device.mark_gap()  # as the live source did at the reconnection
        result = device.feed(e.payload, e.t)
        if result.sample is not None:
            samples.append(result.sample)
            t_host.append(e.t)
            n += 1
        elif result.bad is not None:
            bad_at.append((n, result.bad))

    if ok is None:
        for i, e in enumerate(lines):
            feed(i, e)
    else:
        assert values is not None  # bulk_values gives both or neither
        edges = np.flatnonzero(np.diff(np.concatenate(([0], ok.view(np.int8), [0]))))
        i = row = 0
        for start, end in zip(edges[0::2].tolist(), edges[1::2].tolist(), strict=True):
            for j in range(i, start):
                feed(j, lines[j])
            stack()
            t, gyr, acc, mag, temp, gap = device.feed_rows(values[row : row + end - start])
            parts.append((t, gyr, acc, mag, temp, True, bool(np.isfinite(temp).any()), gap))
            t_host.extend(e.t for e in lines[start:end])
            n += end - start
            row += end - start
            i = end
        for j in range(i, len(lines)):
            feed(j, lines[j])
    if not n:
        raise FormatError(f"{rec.path}: no samples could be decoded ({decoder.bad} bad lines)")
    if not parts:
        data = ImuData.from_samples(samples)
    else:
        stack()
        t, gyr, acc, mag, temp, has_mag, has_temp, gap = zip(*parts, strict=True)
        gap = np.concatenate(gap)
        data = ImuData(
            t=np.concatenate(t),
            gyr=np.concatenate(gyr),
            acc=np.concatenate(acc),
            mag=np.concatenate(mag) if any(has_mag) else None,
            temp=np.concatenate(temp) if any(has_temp) else None,
            gap=gap if gap.any() else None,
        )
    data.meta.update(
        format="recording",
        path=str(rec.path),
        protocol=rec.protocol,
        header=rec.header,
        warnings=rec.warnings,
        bad_lines=device.decoder.bad,
        bad_at=bad_at,
        bad_reasons=dict(device.decoder.reasons),
        calibration=device.calibration.active(),
        calibration_stage=device.calibration,
        t_host=np.array(t_host),
    )
    if device.explicit and device.profile is not None:
        data.meta["gyro_range_dps"] = device.profile.gyro_limit_dps()  # where its gyro clips (the filter's)
    return data
