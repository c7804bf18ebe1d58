"""Where the package's shared files (package.xml, config/*.yaml) are.

A wheel install puts them under ``<prefix>/share/bento_switching`` (and the ament index
marker under ``<prefix>/share/ament_index``), as colcon would. An editable install
(``pip install -e``, what ``make`` does) cannot install ``data_files`` (a known setuptools
limitation), so there the source tree itself is the share directory.
"""
from __future__ import annotations

import sys
from pathlib import Path

PACKAGE = "bento_switching"
_SOURCE = Path(__file__).resolve().parents[1]


def share_dir() -> Path:
    """The directory holding ``package.xml`` and ``config/`` (installed, else the source tree)."""
    installed = Path(sys.prefix) / "share" / PACKAGE
    for candidate in (installed, _SOURCE):
        if (candidate / "package.xml").is_file():
            return candidate
    raise FileNotFoundError(f"{PACKAGE}: no package.xml under {installed} or {_SOURCE}; "
                            "is the package installed?")


def config_file(name: str) -> Path:
    """Path of ``config/<name>`` (``.yaml`` added when missing); FileNotFoundError names it."""
    if not name.endswith(".yaml"):
        name += ".yaml"
    path = share_dir() / "config" / name
    if not path.is_file():
        available = sorted(p.name for p in path.parent.glob("*.yaml"))
        raise FileNotFoundError(f"{path}: no such config (available: {', '.join(available)})")
    return path
