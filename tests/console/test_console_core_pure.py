"""The console core stays pure: importing it brings in no Zenoh and no sockets."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import REPO


def test_core_modules_do_not_import_zenoh_or_websockets():
    code = (
        "import sys, pkgutil, importlib, services.console.core as core\n"
        "for m in pkgutil.iter_modules(core.__path__):\n"
        "    importlib.import_module(f'services.console.core.{m.name}')\n"
        "bad = [n for n in ('zenoh', 'websockets', 'asyncio') if n in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(REPO)},
        timeout=30,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
