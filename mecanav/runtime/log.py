"""Logging set-up for a mecanav process: one format, level from config or env."""

from __future__ import annotations

import logging
import os


def setup_logging(service: str, level: str | None = None) -> None:
    """Log to stderr as ``time level service: message``; level from ``MECANAV_LOG``."""
    logging.basicConfig(
        level=(level or os.environ.get("MECANAV_LOG", "INFO")).upper(),
        format=f"%(asctime)s %(levelname)s {service}: %(message)s",
        datefmt="%H:%M:%S",
        force=True,
    )
