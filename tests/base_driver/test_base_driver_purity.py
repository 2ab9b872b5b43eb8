"""The base driver's config imports no numpy: the Pi reads it before anything."""

from __future__ import annotations

import subprocess
import sys


def test_config_imports_without_numpy() -> None:
    code = "import sys, services.base_driver.config\nprint(' '.join(sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert "numpy" not in out.stdout.split()
