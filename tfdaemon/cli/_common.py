"""Helpers shared by subcommands: config path defaults and logging."""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

REPO_CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
SYSTEM_CONFIG = Path("/etc/tfdaemon/tfdaemon.yaml")


def installed_config() -> Path | None:
    """The default config an install carries, ``<prefix>/share/tfdaemon/config/tfdaemon.yaml``
    (pyproject's data-files), found through the distribution's file list."""
    import importlib.metadata as md

    try:
        files = md.distribution("tfdaemon").files or []
    except md.PackageNotFoundError:
        return None
    for f in files:
        if f.as_posix().endswith("share/tfdaemon/config/tfdaemon.yaml"):
            path = Path(str(f.locate())).resolve()
            if path.is_file():
                return path
    return None


def default_config_path() -> Path:
    """The config used without ``-c``, first found of: the checkout's config/tfdaemon.yaml
    (run from a checkout), /etc/tfdaemon/tfdaemon.yaml (the box's own), the copy the
    install carries under <prefix>/share/tfdaemon/. None found: /etc's path, so the
    error names the file a box is expected to have."""
    if REPO_CONFIG.is_file():
        return REPO_CONFIG
    if SYSTEM_CONFIG.is_file():
        return SYSTEM_CONFIG
    return installed_config() or SYSTEM_CONFIG


def setup_logging(level: str = "info") -> None:
    # Under systemd the journal stamps time and unit: keep lines short there.
    fmt = "%(levelname)s %(message)s" if os.environ.get("JOURNAL_STREAM") else (
        "%(asctime)s %(levelname)s %(message)s"
    )
    logging.basicConfig(level=getattr(logging, level.upper(), logging.INFO), format=fmt,
                        stream=sys.stderr)
