"""The fusion core: one module per filter, registered by name.

``create("dcm", kp_yaw=0.5)`` builds a filter; ``FILTERS`` maps names to classes; the name
``default`` always means the recommended filter (:data:`DEFAULT_FILTER`).
"""

from __future__ import annotations

from ..errors import UserError
from .base import Filter, Flags, describe_params
from .dcm import DcmFilter
from .decoupled import DecoupledFilter
from .ekf import EkfFilter
from .madgwick import MadgwickFilter
from .mahony import MahonyFilter
from .quaternion import QuaternionFilter
from .tilt_compass import TiltCompassFilter

FILTERS: dict[str, type[Filter]] = {}


def register(cls: type[Filter]) -> type[Filter]:
    if cls.name in FILTERS or cls.name == "default":
        raise ValueError(f"filter name {cls.name!r} taken")
    FILTERS[cls.name] = cls
    return cls


for _cls in (DcmFilter, DecoupledFilter, QuaternionFilter, TiltCompassFilter, MahonyFilter, MadgwickFilter, EkfFilter):
    register(_cls)

DEFAULT_FILTER = "decoupled"


def resolve(name: str) -> str:
    """The registered name behind ``name`` (``default`` -> the recommended filter)."""
    key = DEFAULT_FILTER if name == "default" else name
    if key not in FILTERS:
        known = ", ".join(sorted(FILTERS) + ["default"])
        raise UserError(f"unknown filter {name!r} (known: {known}; see 'ahrs-viz filters')")
    return key


def filter_class(name: str) -> type[Filter]:
    return FILTERS[resolve(name)]


def create(name: str, params=None, **overrides) -> Filter:
    """A new filter by name, from a parameters record and/or keyword overrides."""
    cls = filter_class(name)
    unknown = set(overrides) - {f["name"] for f in describe_params(cls.Params)}
    if unknown:
        raise UserError(f"filter {cls.name!r} has no parameter(s) {', '.join(sorted(unknown))}")
    return cls(params, **overrides)


def with_gyro_range(name: str, params, range_dps: float | None):
    """``params`` (a Params record, or None: the defaults) of filter ``name`` with the gyro's full
    scale (°/s, a device profile's) as ``gyro_range``, where the filter takes one and it is not set
    already; unchanged otherwise (no range known, or a filter without the parameter)."""
    if not range_dps or not range_dps > 0.0:
        return params
    cls = filter_class(name)
    if "gyro_range" not in {f["name"] for f in describe_params(cls.Params)}:
        return params
    p = cls.Params() if params is None else params
    if getattr(p, "gyro_range", 0.0):
        return params
    import dataclasses

    return dataclasses.replace(p, gyro_range=float(range_dps))


def listing() -> list[tuple[str, str]]:
    """(name, one-line description) of every filter, ``default`` last."""
    rows = [(n, FILTERS[n].description) for n in FILTERS]
    rows.append(("default", f"the recommended filter (currently {DEFAULT_FILTER})"))
    return rows


__all__ = [
    "DEFAULT_FILTER",
    "FILTERS",
    "Filter",
    "Flags",
    "create",
    "describe_params",
    "filter_class",
    "listing",
    "register",
    "resolve",
    "with_gyro_range",
]
