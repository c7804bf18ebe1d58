"""Parameters from ROS parameter files, read one way for every driver (ROS-free).

The ROS nodes get theirs from rclpy (``--params-file``, in the order the plan lists the
files, then the plan's overrides); the in-process engine and ``bento evaluate --relearn``
get theirs from :func:`node_params`, which reads the same files the same way: the node's
``ros__parameters``, nested mappings flattened to dotted names (``user.press_interval``),
later files over earlier ones. A role fills what is not given with its own defaults
(:attr:`bento_control.roles.base.Role.PARAMS`, which are also the ROS nodes' defaults).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from bento_sim import yamlio


class ConfigError(ValueError):
    """A parameter file that cannot be read (one line, naming the file)."""


def flatten(params: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """{"user": {"speed": [...]}} -> {"user.speed": [...]} (ROS's nested parameter names)."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out |= flatten(value, name + ".")
        else:
            out[name] = value
    return out


def read(path: str | Path) -> Mapping[str, Any]:
    """A YAML file's top-level mapping; ConfigError (naming the file) if it is not one."""
    try:
        data = yamlio.safe_load(Path(path).read_text()) or {}
    except FileNotFoundError as err:
        raise ConfigError(f"config file {path} does not exist") from err
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the parameter file: {err.strerror}") from err
    except yaml.YAMLError as err:  # one line: the problem and where
        mark = getattr(err, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        what = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError(f"{path}: not YAML: {what}{where}") from err
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: not a mapping of parameters")
    return data


def node_params(files: Sequence[str | Path], node: str) -> dict[str, Any]:
    """The parameters ``node`` gets from ``files`` (applied in order), flattened."""
    out: dict[str, Any] = {}
    for f in files:
        data = read(f)
        section = data.get(node) or data.get(f"/{node}") or {}
        params = section.get("ros__parameters") if isinstance(section, Mapping) else None
        if params is None:
            continue
        if not isinstance(params, Mapping):
            raise ConfigError(f"{f}: {node}.ros__parameters is not a mapping")
        out |= flatten(params)
    return out


_REQUIRED = object()


def effective(files: Sequence[str | Path], node: str, name: str, default: Any = _REQUIRED) -> Any:
    """The value ``node`` gets for parameter ``name`` from ``files`` (else ``default``;
    without one, ConfigError when no file sets it)."""
    params = node_params(files, node)
    if name in params:
        return params[name]
    if default is _REQUIRED:
        raise ConfigError(f"no parameter file of {', '.join(map(str, files))} sets "
                          f"{node}.{name}")
    return default
