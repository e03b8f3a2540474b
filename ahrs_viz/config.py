"""Configuration: YAML (a bounded ``yaml.SafeLoader``: :func:`load_yaml_text`) into frozen dataclasses.

The loader refuses, in one line, what a hostile file would use to exhaust memory or time: more than
:data:`MAX_YAML_BYTES`, nesting deeper than :data:`MAX_DEPTH`, aliases expanding to more than
:data:`MAX_NODES` nodes (billion laughs), integers of more than :data:`MAX_INT_DIGITS` digits.

Every error names the file, the key (as a dotted path) and the value: an unknown key, a wrong type
or a value out of range is refused rather than guessed at.

A dataclass field may carry ``metadata={"range": (lo, hi)}`` (either bound None) and
``metadata={"choices": (...)}``; nested dataclasses are read from nested mappings.
"""

from __future__ import annotations

import dataclasses
import reprlib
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


MAX_YAML_BYTES = 1 << 20  # a configuration or profile is a few kB
MAX_DEPTH = 50  # nesting of mappings and lists
MAX_NODES = 100_000  # nodes once aliases are expanded
MAX_INT_DIGITS = 30


class _BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with bounds on depth, alias expansion and integer size."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: yaml.Node | int | None) -> yaml.Node:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.YAMLError(f"nested deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def get_single_node(self) -> yaml.Node | None:
        node = super().get_single_node()
        if node is not None:
            _count_nodes(node)
        return node

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        digits = sum(c.isalnum() for c in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise yaml.YAMLError(
                f"line {node.start_mark.line + 1}: an integer of {digits} digits (at most {MAX_INT_DIGITS})"
            )
        return super().construct_yaml_int(node)


_BoundedLoader.add_constructor("tag:yaml.org,2002:int", _BoundedLoader.construct_yaml_int)


def _count_nodes(root: yaml.Node) -> None:
    """Refuse a document that expands (aliases followed) to more than MAX_NODES nodes; each distinct
    node is sized once, so this costs the document's size, not its expansion."""
    size: dict[int, int] = {}
    order: list[yaml.Node] = []
    stack = [root]
    while stack:  # (no recursion: the depth is bounded, but plainly so)
        node = stack.pop()
        if id(node) in size:
            continue
        size[id(node)] = 0
        order.append(node)
        if isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
        elif isinstance(node, yaml.MappingNode):
            stack.extend(x for kv in node.value for x in kv)
    for node in reversed(order):
        if isinstance(node, yaml.SequenceNode):
            n = 1 + sum(size[id(c)] for c in node.value)
        elif isinstance(node, yaml.MappingNode):
            n = 1 + sum(size[id(x)] for kv in node.value for x in kv)
        else:
            n = 1
        size[id(node)] = min(n, MAX_NODES + 1)
        if n > MAX_NODES:
            raise yaml.YAMLError(f"aliases expand it to more than {MAX_NODES} values (a 'billion laughs' file?)")


def nesting(value: object) -> int:
    """How deep lists and mappings nest in ``value`` (without recursion)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict):
            v = list(v.values())
        if isinstance(v, (list, tuple)):
            deepest = max(deepest, d)
            stack.extend((x, d + 1) for x in v)
    return deepest


def load_yaml_text(text: str, source: str = "<yaml>") -> Any:
    """``text`` as YAML with the bounds above; any problem is one :class:`ConfigError` line."""
    if len(text) > MAX_YAML_BYTES:
        raise ConfigError(f"{source}: {len(text)} characters, more than the {MAX_YAML_BYTES} a configuration may have")
    try:
        loader = _BoundedLoader(text)
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ConfigError(f"{source}{where}: not valid YAML ({problem[:200]})") from None
    except (RecursionError, ValueError, OverflowError) as e:  # (bounded above; belt and braces)
        raise ConfigError(f"{source}: not valid YAML ({type(e).__name__}: {str(e)[:200]})") from None


def _show(value: object) -> str:
    """A value in an error message: its repr, cut (a hostile value may be huge)."""
    r = reprlib.repr(value)
    return r if len(r) <= 120 else r[:117] + "..."


def read_yaml(path: str | Path) -> dict:
    """A YAML mapping from ``path``; errors name the file (and line, for syntax errors)."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_YAML_BYTES:
            raise ConfigError(
                f"{path}: {path.stat().st_size} bytes, more than the {MAX_YAML_BYTES} a configuration may have"
            )
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot read ({getattr(e, 'strerror', None) or e})") from None
    data = load_yaml_text(text, str(path))
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys to values at the top, found {type(data).__name__}")
    return data


def _type_name(tp: object) -> str:
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp: Any, where: str, source: str, meta: dict) -> Any:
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
        raise ConfigError(f"{source}: {where}: {_show(value)} is not one of {', '.join(_type_name(a) for a in inner)}")
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: {where}: expected a mapping, found {_show(value)}")
        return from_dict(tp, value, source, prefix=f"{where}.")
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{source}: {where}: expected a list, found {_show(value)}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(
                    f"{source}: {where}: expected {len(args)} values, found {len(value)} ({_show(value)})"
                )
            return tuple(
                _convert(v, a, f"{where}[{i}]", source, {}) for i, (v, a) in enumerate(zip(value, args, strict=True))
            )
        item = args[0] if args else Any
        out = [_convert(v, item, f"{where}[{i}]", source, {}) for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: {where}: expected a mapping, found {_show(value)}")
        return dict(value)
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {where}: expected true or false, found {_show(value)}")
        return value
    if tp in (int, float):
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or (tp is int and isinstance(value, float) and not value.is_integer())
        ):
            raise ConfigError(f"{source}: {where}: expected a number ({tp.__name__}), found {_show(value)}")
        value = tp(value)
        lo, hi = meta.get("range", (None, None))
        if (lo is not None and value < lo) or (hi is not None and value > hi) or value != value:
            raise ConfigError(f"{source}: {where}: {_show(value)} is out of range [{lo}, {hi}]")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{source}: {where}: expected text, found {_show(value)}")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(f"{source}: {where}: {_show(value)} is not one of {', '.join(map(str, choices))}")
        return value
    return value


def from_dict(cls: type[T], data: dict, source: str = "<config>", prefix: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, refusing unknown keys and bad values with a clear message."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: {prefix.rstrip('.') or 'top level'}: expected a mapping, found {_show(data)}")
    hints = typing.get_type_hints(cls)
    # (cast: T stands for any dataclass, and a TypeVar cannot be bound to "a dataclass type")
    fields = {f.name: f for f in dataclasses.fields(typing.cast(Any, cls))}
    unknown = [k for k in data if k not in fields]
    if unknown:
        k = unknown[0]
        raise ConfigError(
            f"{source}: {prefix}{k}: unknown key (value {_show(data[k])}); known keys: {', '.join(fields)}"
        )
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
