"""YAML text to Python data with PyYAML's safe constructor on libyaml's parser when PyYAML
was built with it (about 10 times faster than the pure-Python parser; the same data and the
same ``yaml.YAMLError`` classes), else on the pure-Python one."""
from __future__ import annotations

from typing import Any

import yaml

#: the safe loader on libyaml (``yaml.CSafeLoader``) if this PyYAML has it
LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def safe_load(text: str) -> Any:
    """``yaml.safe_load(text)``, parsed by :data:`LOADER`."""
    return yaml.load(text, Loader=LOADER)  # noqa: S506 (a safe loader)
