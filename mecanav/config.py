"""The robot's configuration: one TOML file, decoded into typed structs.

Sections: top-level ``name`` (the robot's name, prefix of every key),
``[zenoh]``, ``[robot]`` (the shared description: wheels, encoders, mounts,
limits) and one section per service. Every field has a default, so an empty
file is a valid configuration of the seed robot. A wrong field, type or
value fails at start with the file, the field's path and the reason (an
enum's allowed values; a section's own cross-field check, a minimum above
its maximum, names the section: ``- at `$.slam```)::

    ConfigError: robot.toml: Expected `float`, got `str` - at `$.robot.wheel_diameter_m`
    ConfigError: robot.toml: laser_min_dist (8) must be below laser_max_dist (7.5) - …
"""

from __future__ import annotations

import importlib
import importlib.util
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import msgspec

from mecanav.robot import RobotDescription
from mecanav.runtime.session import ZenohSettings
from mecanav.settings import Section
from mecanav.validation import explain

RobotName = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_\-.]+$")]


class ConfigError(ValueError):
    """A configuration file that cannot be used, and why."""


SERVICES = (
    "base_driver",
    "lidar",
    "imu_bridge",
    "fusion",
    "slam",
    "amcl",
    "planner",
    "explore",
    "sim",
    "console",
)
"""Every service, in start order; each may have a ``[<service>]`` section."""


class CommonConfig(Section, frozen=True, kw_only=True):
    """The sections every process reads."""

    name: RobotName = "robot"
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    sim_time: bool = False
    # glibc malloc heaps per service process (0: glibc's own, 8 per core).
    # Measured in a 0.1 sim-h soak: the planner's RSS grew 19 % with glibc's
    # default, 1.9 % with 2 (mecanav.runtime.memory).
    malloc_arenas: Annotated[int, msgspec.Meta(ge=0)] = 2
    # Freed heap pages handed back every so many seconds (0: never): the
    # planner held up to 50 MB freed beside 17 MB in use without it.
    malloc_trim_s: Annotated[float, msgspec.Meta(ge=0)] = 10.0
    zenoh: ZenohSettings = ZenohSettings()
    robot: RobotDescription = RobotDescription()


def _service_sections() -> list[tuple[str, type, msgspec.Struct]]:
    """``(name, type, default)`` of each service's config struct.

    A service's section is the class ``<CamelName>Config`` in
    ``services/<name>/config.py`` (``base_driver`` → ``BaseDriverConfig``),
    so adding a service adds its section without an edit here.
    """
    sections = []
    for service in SERVICES:
        module_name = f"services.{service}.config"
        if importlib.util.find_spec(module_name) is None:
            continue
        module = importlib.import_module(module_name)
        class_name = "".join(part.title() for part in service.split("_")) + "Config"
        config_type = getattr(module, class_name)
        sections.append((service, config_type, config_type()))
    return sections


if TYPE_CHECKING:

    class MecanavConfig(CommonConfig, frozen=True, kw_only=True):
        """Everything a mecanav process can be configured with: ``CommonConfig``
        plus one section per service (``config.amcl``, ``config.fusion`` …)."""

        # The service sections are found when this module loads, and the
        # ground floor imports no service: to a type checker each one is Any,
        # and a node names its section's type (``cfg: AmclConfig = config.amcl``).
        def __getattr__(self, service: str) -> Any: ...

else:
    MecanavConfig = msgspec.defstruct(
        "MecanavConfig",
        _service_sections(),
        bases=(CommonConfig,),
        frozen=True,
        forbid_unknown_fields=True,
        kw_only=True,
        module=__name__,
    )


def load_config(path: Path | None = None, robot: str | None = None) -> MecanavConfig:
    """The effective config: ``path`` (or ``$MECANAV_CONFIG``, or defaults), with
    the robot's name from ``robot``, else ``$MECANAV_ROBOT``, else the file.
    """
    if path is None and os.environ.get("MECANAV_CONFIG"):
        path = Path(os.environ["MECANAV_CONFIG"])
    config = MecanavConfig() if path is None else _decode(path)
    name = robot or os.environ.get("MECANAV_ROBOT")
    if name:
        try:
            config = msgspec.convert(
                {**msgspec.to_builtins(config), "name": name}, MecanavConfig
            )
        except msgspec.ValidationError as err:
            raise ConfigError(f"robot name {name!r}: {err}") from err
    return config


def _decode(path: Path) -> MecanavConfig:
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(
            f"{path}: cannot read the config file: {err.strerror}"
        ) from err
    try:
        return msgspec.toml.decode(data, type=MecanavConfig)
    except msgspec.ValidationError as err:
        raise ConfigError(f"{path}: {explain(err, MecanavConfig)}") from err
    except (msgspec.DecodeError, ValueError) as err:
        # tomllib lets ValueError through for an integer of over 4300 digits.
        raise ConfigError(f"{path}: not valid TOML: {err}") from err


def dump_config(config: MecanavConfig) -> str:
    """``config`` as TOML text, every default spelled out."""
    return msgspec.toml.encode(config).decode()
