"""Validation helpers shared by the configuration files (robot, sites, cameras): every
problem becomes one ConfigError naming the file, where in it, and what is wrong."""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from .errors import ConfigError


@dataclass(frozen=True)
class Spread:
    """A quantity's mean and standard deviation, as files give distributions."""

    mean: float
    sd: float


def fail(path: Path, where: str, message: str) -> ConfigError:
    return ConfigError(f"{path}: {where}: {message}")


class AliasRefused(Exception):
    pass


class NoAliasLoader(yaml.SafeLoader):
    """YAML without anchors' aliases: a file of nested aliases expands to billions of nodes (and
    hangs the loader); no file of this toolkit needs one."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise AliasRefused(f"line {mark.line + 1}: YAML aliases (*name) are not accepted in configuration files")
        return super().compose_node(parent, index)


def read_yaml_mapping(path: Path, what: str) -> dict:
    try:
        doc = yaml.load(Path(path).read_text(encoding="utf-8"), Loader=NoAliasLoader)
    except FileNotFoundError:
        raise ConfigError(f"{path}: {what} not found") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: the {what} is not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: a folder, not a {what}") from None
    except AliasRefused as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}".splitlines()[0]) from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: the {what} must be a mapping")
    return doc


def unknown_keys(path: Path, where: str, given: dict, allowed) -> None:
    """Reject keys not in `allowed`, naming the nearest valid one."""
    for key in given:
        if key not in allowed:
            near = difflib.get_close_matches(str(key), list(allowed), n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise fail(path, where, f"unknown key '{key}'{hint}")


def mapping(path: Path, where: str, parent: dict, key: str) -> dict:
    if key not in parent:
        raise fail(path, where, f"missing key '{key}'")
    value = parent[key]
    if not isinstance(value, dict):
        raise fail(path, f"{where}.{key}" if where != "top level" else key, "must be a mapping")
    return value


def number(
    path: Path,
    where: str,
    parent: dict,
    key: str,
    low: float | None = None,
    high: float | None = None,
    default: float | None = None,
) -> float:
    if key not in parent:
        if default is not None:
            return float(default)
        raise fail(path, where, f"missing key '{key}'")
    value = parent[key]
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 1e300:
        raise fail(path, where, f"'{key}' is an integer of {len(str(abs(value)))} digits, not a usable number")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise fail(path, where, f"'{key}' must be a finite number, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        bounds = f"[{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}]"
        raise fail(path, where, f"'{key}' = {value:g} is outside {bounds}")
    return float(value)


def vector(path: Path, where: str, parent: dict, key: str, size: int) -> list[float]:
    value = parent.get(key)
    if not isinstance(value, list) or len(value) != size:
        raise fail(path, where, f"'{key}' must be a list of {size} numbers, got {value!r}")
    return [number(path, where, {f"{key}[{i}]": v}, f"{key}[{i}]") for i, v in enumerate(value)]


def text(path: Path, where: str, parent: dict, key: str, choices=None) -> str:
    value = parent.get(key)
    if not isinstance(value, str) or not value:
        raise fail(path, where, f"'{key}' must be a non-empty string")
    if choices is not None and value not in choices:
        raise fail(path, where, f"'{key}' must be one of {', '.join(choices)}, got {value!r}")
    return value
