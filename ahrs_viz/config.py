"""Configuration: YAML (``yaml.safe_load`` only) into frozen dataclasses.

Every error names the file, the key (as a dotted path) and the value: an unknown key, a wrong type
or a value out of range is refused rather than guessed at.

A dataclass field may carry ``metadata={"range": (lo, hi)}`` (either bound None) and
``metadata={"choices": (...)}``; nested dataclasses are read from nested mappings.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml

from .earth import Location
from .errors import UserError
from .resources import data_file

T = TypeVar("T")


class ConfigError(UserError):
    pass


def read_yaml(path: str | Path) -> dict:
    """A YAML mapping from ``path``; errors name the file (and line, for syntax errors)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot read ({getattr(e, 'strerror', None) or e})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ConfigError(f"{path}{where}: not valid YAML ({problem})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys to values at the top, found {type(data).__name__}")
    return data


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp, where: str, source: str, meta: dict):
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return _convert(value, inner[0], where, source, meta)
        for a in inner:
            try:
                return _convert(value, a, where, source, meta)
            except ConfigError:
                continue
        raise ConfigError(f"{source}: {where}: {value!r} is not one of {', '.join(_type_name(a) for a in inner)}")
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: {where}: expected a mapping, found {value!r}")
        return from_dict(tp, value, source, prefix=f"{where}.")
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{source}: {where}: expected a list, found {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{source}: {where}: expected {len(args)} values, found {len(value)} ({value!r})")
            return tuple(_convert(v, a, f"{where}[{i}]", source, {}) for i, (v, a) in enumerate(zip(value, args)))
        item = args[0] if args else Any
        out = [_convert(v, item, f"{where}[{i}]", source, {}) for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: {where}: expected a mapping, found {value!r}")
        return dict(value)
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {where}: expected true or false, found {value!r}")
        return value
    if tp in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (tp is int and isinstance(value, float)
                                                                               and not value.is_integer()):
            raise ConfigError(f"{source}: {where}: expected a number ({tp.__name__}), found {value!r}")
        value = tp(value)
        lo, hi = meta.get("range", (None, None))
        if (lo is not None and value < lo) or (hi is not None and value > hi) or value != value:
            raise ConfigError(f"{source}: {where}: {value!r} is out of range [{lo}, {hi}]")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: {where}: expected text, found {value!r}")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(f"{source}: {where}: {value!r} is not one of {', '.join(map(str, choices))}")
        return value
    return value


def from_dict(cls: type[T], data: dict, source: str = "<config>", prefix: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, refusing unknown keys and bad values with a clear message."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: {prefix.rstrip('.') or 'top level'}: expected a mapping, found {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = [k for k in data if k not in fields]
    if unknown:
        k = unknown[0]
        raise ConfigError(f"{source}: {prefix}{k}: unknown key (value {data[k]!r}); known keys: "
                          f"{', '.join(fields)}")
    kwargs = {}
    for name, value in data.items():
        f = fields[name]
        kwargs[name] = _convert(value, hints[name], f"{prefix}{name}", source, dict(f.metadata))
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{source}: {prefix.rstrip('.') or 'top level'}: {e}") from None


def merge(base: dict, overlay: dict) -> dict:
    """``overlay`` on top of ``base``, recursively for nested mappings."""
    out = dict(base)
    for k, v in overlay.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


# --------------------------------------------------------------------------- the application's settings


@dataclass(frozen=True)
class DashboardSettings:
    refresh_hz: float = field(default=30.0, metadata={"range": (1.0, 120.0)})
    pose_hz: float = field(default=60.0, metadata={"range": (1.0, 240.0)})
    history_seconds: float = field(default=60.0, metadata={"range": (1.0, 3600.0)})
    plot_hz: float = field(default=10.0, metadata={"range": (1.0, 30.0)})
    plot_window_s: float = field(default=20.0, metadata={"range": (2.0, 3600.0)})
    model: str = field(default="aircraft", metadata={"choices": ("aircraft", "board")})
    declination_deg: float | None = field(default=None, metadata={"range": (-180.0, 180.0)})
    compare: tuple[str, ...] = ()
    profile_folders: tuple[str, ...] = ()  # besides the current folder, where the calibration tab may save


@dataclass(frozen=True)
class ReplaySettings:
    # Folders the recordings browser lists (besides the shipped recordings/ and ./recordings);
    # the GUI's export writes into the first. ~ is expanded; relative paths are under the current folder.
    folders: tuple[str, ...] = ()
    compare: tuple[str, ...] = ("dcm",)  # filters compared with the main one when a replay opens
    speed: float = field(default=1.0, metadata={"range": (0.1, 10.0)})
    loop: bool = True

    def __post_init__(self) -> None:
        for i, f in enumerate(self.folders):
            if not f.strip() or "\x00" in f:
                raise ValueError(f"folders[{i}]: {f!r} is not a folder name")


@dataclass(frozen=True)
class Settings:
    filter: str = "default"
    dashboard: DashboardSettings = field(default_factory=DashboardSettings)
    replay: ReplaySettings = field(default_factory=ReplaySettings)
    location: Location | None = None  # where the device is: declination and expected field (WMM)


DEFAULT_CONFIG = "default.yaml"


def load_settings(path: str | Path | None = None) -> Settings:
    """The shipped defaults (configs/default.yaml), with the user's file on top when given."""
    shipped = data_file("configs", DEFAULT_CONFIG)
    data = read_yaml(shipped)
    settings = from_dict(Settings, data, str(shipped))
    if path is None:
        return settings
    user = read_yaml(path)
    return from_dict(Settings, merge(data, user), str(path))
