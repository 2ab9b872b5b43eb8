"""The layering the code relies on, checked from the sources.

- A service's ``core/`` is pure: it imports no middleware, clock, file,
  process or logging module — statically, and in a fresh interpreter not even
  through what it imports.
- A service imports no other service and nothing from the harness.
- ``mecanav/`` and ``schemas/`` import no service and no harness: the CLI
  reaches those by name (importlib), as it reaches the nodes.

Each failure names the file, the line and the import.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

SERVICES = sorted(
    p.name for p in (REPO / "services").iterdir() if (p / "node.py").is_file()
)
# What a pure core may not import: the middleware, the clock, files and
# processes, threads, logging and the devices.
CORE_BANNED = {
    "asyncio",
    "gzip",
    "io",
    "logging",
    "mecanav.runtime",
    "os",
    "pathlib",
    "serial",
    "shutil",
    "socket",
    "subprocess",
    "tempfile",
    "threading",
    "time",
    "websockets",
    "zenoh",
}
# What must not be loaded, even indirectly, once every core module is imported.
CORE_BANNED_LOADED = ("zenoh", "serial", "websockets", "mecanav.runtime")


def imports(path: Path, package: str) -> list[tuple[int, str]]:
    """Every module ``path`` imports, with its line: relative imports resolved
    against ``package`` (the dotted name of the folder ``path`` is in)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = parts[: len(parts) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.append((node.lineno, module))
    return found


def offenders(folder: Path, banned) -> list[str]:
    """``file:line imports X`` for each import under ``folder`` that ``banned``
    (a predicate on the module's dotted name) refuses."""
    found = []
    for path in sorted(folder.rglob("*.py")):
        package = ".".join(path.parent.relative_to(REPO).parts)
        for line, module in imports(path, package):
            if banned(module):
                found.append(f"{path.relative_to(REPO)}:{line} imports {module}")
    return found


def _within(module: str, names) -> bool:
    return any(module == n or module.startswith(n + ".") for n in names)


def test_the_tree_has_the_services_it_is_checked_for():
    assert len(SERVICES) >= 10 and "slam" in SERVICES and "sim" in SERVICES


@pytest.mark.parametrize("service", SERVICES)
def test_a_core_imports_no_middleware_clock_file_or_logging(service):
    core = REPO / "services" / service / "core"
    assert core.is_dir()
    assert offenders(core, lambda m: _within(m, CORE_BANNED)) == []


@pytest.mark.parametrize("service", SERVICES)
def test_a_core_loads_no_middleware_even_indirectly(service):
    # A fresh interpreter: other tests in this process have loaded zenoh.
    code = (
        "import importlib, pkgutil, sys\n"
        f"import services.{service}.core as core\n"
        "for m in pkgutil.walk_packages(core.__path__, core.__name__ + '.'):\n"
        "    importlib.import_module(m.name)\n"
        f"banned = {CORE_BANNED_LOADED!r}\n"
        "print(' '.join(n for n in sys.modules if n.startswith(banned)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == []


@pytest.mark.parametrize("service", SERVICES)
def test_a_service_imports_no_other_service_and_no_harness(service):
    def foreign(module: str) -> bool:
        other_service = module.startswith("services.") and not _within(
            module, (f"services.{service}",)
        )
        return other_service or _within(module, ("harness",))

    assert offenders(REPO / "services" / service, foreign) == []


@pytest.mark.parametrize("package", ["mecanav", "schemas"])
def test_the_ground_floor_imports_no_service_and_no_harness(package):
    assert (
        offenders(REPO / package, lambda m: _within(m, ("services", "harness"))) == []
    )


def test_the_checks_name_what_they_find(tmp_path, monkeypatch):
    """The checks above can fail: a core that reads the clock and a service
    that imports another are named, with their line."""
    monkeypatch.setitem(globals(), "REPO", tmp_path)
    core = tmp_path / "services" / "amcl" / "core"
    core.mkdir(parents=True)
    (core / "filter.py").write_text("import math\nfrom time import monotonic\n")
    (core / "sensor.py").write_text("from ...planner.core import lookup\n")
    assert offenders(core, lambda m: _within(m, CORE_BANNED)) == [
        "services/amcl/core/filter.py:2 imports time"
    ]
    assert offenders(core, lambda m: _within(m, ("services.planner",))) == [
        "services/amcl/core/sensor.py:1 imports services.planner.core"
    ]
