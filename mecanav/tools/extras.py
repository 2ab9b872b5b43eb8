"""Which ``pip install`` brings a module that is missing: from the installed
package's own metadata (``pyproject.toml``'s optional dependencies), so a hint
names only an extra that exists."""

from __future__ import annotations

import re
from importlib import metadata

# Import names that are not their distribution's name.
_DISTRIBUTIONS = {"PIL": "pillow", "yaml": "pyyaml", "serial": "pyserial"}
_EXTRA = re.compile(r"""extra\s*==\s*["']([^"']+)["']""")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def requirements_by_extra() -> dict[str, list[str]]:
    """Each extra of mecanav and the requirements it lists itself (``pi``'s are
    ``mecanav[fusion,imu]``); empty when mecanav is not installed."""
    try:
        requirements = metadata.requires("mecanav") or []
    except metadata.PackageNotFoundError:
        return {}
    extras: dict[str, list[str]] = {}
    for requirement in requirements:
        spec, _, marker = requirement.partition(";")
        extra = _EXTRA.search(marker)
        if extra:
            extras.setdefault(extra.group(1), []).append(spec.strip())
    return extras


def extras_bringing(module: str) -> list[str]:
    """The extras that list ``module``'s distribution themselves, sorted."""
    top = module.partition(".")[0]
    wanted = _normal(_DISTRIBUTIONS.get(top, top))
    return sorted(
        extra
        for extra, specs in requirements_by_extra().items()
        if any(_normal(_NAME.match(spec).group()) == wanted for spec in specs)
    )


def install_hint(module: str | None, service: str | None = None) -> str:
    """The command that installs ``module``: the extra named for ``service`` (or
    for the first word of its name: ``imu_bridge`` → ``imu``) when it brings
    the module, else the only extra that does, else the module by its name
    (every extra when the module is not known)."""
    if not module:
        return "pip install 'mecanav[all]'"
    extras = extras_bringing(module)
    if service:
        for name in (service, service.partition("_")[0]):
            if name in extras:
                return f"pip install 'mecanav[{name}]'"
    own = [e for e in extras if e != "dev"]
    if len(own) == 1:
        return f"pip install 'mecanav[{own[0]}]'"
    top = module.partition(".")[0]
    also = f" (or any of the extras {', '.join(own)})" if own else ""
    return f"pip install {_DISTRIBUTIONS.get(top, top)}{also}"
