"""The core is pure: importing every core module pulls in no zenoh."""

from __future__ import annotations

import subprocess
import sys


def test_core_modules_do_not_import_zenoh():
    code = (
        "import pkgutil, importlib, sys\n"
        "import services.amcl.core as core\n"
        "for m in pkgutil.iter_modules(core.__path__):\n"
        "    importlib.import_module('services.amcl.core.' + m.name)\n"
        "import services.amcl.config, services.amcl.scenario\n"
        "print(any(n == 'zenoh' or n.startswith('zenoh.') for n in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "False"
