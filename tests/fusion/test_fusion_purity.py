"""The fusion core is pure: importing every core module pulls in no Zenoh."""

import pkgutil
import subprocess
import sys

import services.fusion.core as core


def test_core_modules_do_not_import_zenoh():
    modules = [
        f"services.fusion.core.{m.name}" for m in pkgutil.iter_modules(core.__path__)
    ]
    code = (
        "import importlib, sys\n"
        f"for name in {modules!r}: importlib.import_module(name)\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'zenoh'))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert len(modules) >= 10
    assert out.stdout.strip() == "[]"
