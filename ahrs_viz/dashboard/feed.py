"""What the dashboard needs of what it shows: the :class:`Feed` protocol.

A :class:`~ahrs_viz.pipeline.Pipeline` (live, demo) and a replay's
:class:`~ahrs_viz.replay.player.Player` both are one; the panels (:mod:`.timeline`,
:mod:`.calibration_panel`) and the tests see the feed only through these members.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

if TYPE_CHECKING:
    from ..history import RingBuffer


@runtime_checkable
class Feed(Protocol):
    filter_name: str
    history: RingBuffer  # with the pipeline's columns

    @property
    def compare_names(self) -> list[str]: ...

    def latest(self): ...  # -> pipeline.Snapshot

    def filter_state(self) -> dict: ...

    def set_filter(self, name: str, params=None) -> None: ...

    def set_params(self, **changes) -> None: ...

    def set_compare(self, names) -> None: ...

    def reset(self) -> None: ...


class Panel(Protocol):
    """What a panel (the timeline, the calibration tab) sees of the dashboard that holds it."""

    server: object  # the presenter's viser server
    pipeline: Feed
    model: str
