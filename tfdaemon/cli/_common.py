"""Helpers shared by subcommands: config path defaults and logging."""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

REPO_CONFIG = Path(__file__).resolve().parents[2] / "config" / "tfdaemon.yaml"
SYSTEM_CONFIG = Path("/etc/tfdaemon/tfdaemon.yaml")


def default_config_path() -> Path:
    """The checkout's config/tfdaemon.yaml when run from a checkout, else /etc/tfdaemon."""
    return REPO_CONFIG if REPO_CONFIG.is_file() else SYSTEM_CONFIG


def setup_logging(level: str = "info") -> None:
    # Under systemd the journal stamps time and unit: keep lines short there.
    fmt = "%(levelname)s %(message)s" if os.environ.get("JOURNAL_STREAM") else (
        "%(asctime)s %(levelname)s %(message)s"
    )
    logging.basicConfig(level=getattr(logging, level.upper(), logging.INFO), format=fmt,
                        stream=sys.stderr)
