"""Replay: a whole file pre-computed and indexed, so any instant can be shown and scrubbed to.

- :func:`open_replay` (:mod:`.session`): decode, run the filters in batch, errors against the
  reference, markers; a :class:`ReplaySession` gives the dashboard's snapshot at any instant and
  BROAD's metrics over the file or a range.
- :class:`Player` (:mod:`.player`): play, pause, seek, step, loop; the dashboard's feed in a replay.
- :mod:`.folders`: the recordings browser's folders and the one safe way from a name to a file.
- :mod:`.export`: a time range to a new recording or plain CSV.
"""

from .markers import Marker
from .player import Player, check_speed
from .session import ReplaySession, Track, open_replay, session_from_data

__all__ = ["Marker", "Player", "ReplaySession", "Track", "check_speed", "open_replay", "session_from_data"]
