"""Line protocols of the devices ahrs-viz reads, each a :class:`~.base.Decoder`.

Decoders turn one received line (bytes, without its CR/LF) into an :class:`ImuSample`, or reject it
with a reason. They never raise: a bad line is counted and the stream goes on. Each protocol also
has an encoder, which writes what such a device sends (the fake device and the tests use it).
"""

from __future__ import annotations

from ...errors import UserError
from .base import Decoder, LineResult
from .pololu import PololuDecoder, PololuEncoder
from .raw import RawDecoder, RawEncoder
from .razor import RazorDecoder, RazorEncoder

# In the order --protocol auto tries them.
DECODERS: dict[str, type[Decoder]] = {cls.name: cls for cls in (PololuDecoder, RazorDecoder, RawDecoder)}
ENCODERS = {"pololu": PololuEncoder, "razor": RazorEncoder, "raw": RawEncoder}


def check_protocol(protocol: str) -> str:
    if protocol not in DECODERS:
        raise UserError(f"unknown protocol {protocol!r} (known: {', '.join(DECODERS)})")
    return protocol


def decoder_for(protocol: str, profile=None) -> Decoder:
    return DECODERS[check_protocol(protocol)](profile)


def recognise(line: bytes) -> str | None:
    """The protocol ``line`` is typical of, or None (for ``--protocol auto``)."""
    for name, cls in DECODERS.items():
        if cls.recognises(line):
            return name
    return None


__all__ = ["DECODERS", "ENCODERS", "Decoder", "LineResult", "check_protocol", "decoder_for", "recognise"]
