"""The core imports neither zenoh nor serial; config imports no numpy."""

from __future__ import annotations

import subprocess
import sys

CORE = [
    "errors",
    "framing",
    "kinematics",
    "limits",
    "odometry",
    "params",
    "protocol",
    "stream",
    "timebase",
]


def _modules_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys\nprint(' '.join(sys.modules))"],
        capture_output=True,
        text=True,
        check=True,
    )
    return set(out.stdout.split())


def test_core_modules_do_not_import_zenoh_or_serial() -> None:
    mods = _modules_after(
        "\n".join(f"import services.base_driver.core.{m}" for m in CORE)
    )
    assert "zenoh" not in mods
    assert "serial" not in mods


def test_config_imports_without_numpy() -> None:
    assert "numpy" not in _modules_after("import services.base_driver.config")
