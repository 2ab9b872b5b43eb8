"""What the CLI tells a person, checked without a network: install hints,
session errors, strict JSON, near matches of keys."""

from __future__ import annotations

import ast
import logging
import sys
from importlib import metadata

import msgspec
import pytest

from mecanav import cli
from mecanav.config import SERVICES, MecanavConfig
from mecanav.runtime.session import TlsSettings, ZenohSettings, session_error
from mecanav.tools.extras import extras_bringing, install_hint, requirements_by_extra
from mecanav.validation import decode_json_strict
from schemas import Diagnostics, KeyNameError, Keys, Localization, TwistStamped
from tests.conftest import REPO

ZENOH_TIMEOUT = (
    "Unable to connect to any of [Single(tcp/127.0.0.1:9)]. Timeout! at "
    "/root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/zenoh/src/net/"
    "runtime/orchestrator.rs:388."
)


def _third_party_imports(service: str) -> set[str]:
    """The modules a service's sources import at their top (an import inside
    a function may be optional) that are neither the standard library nor
    mecanav's own packages."""
    ours = {"mecanav", "schemas", "services", "harness", "tests"}
    found = set()
    for path in (REPO / "services" / service).rglob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            else:
                continue
            for name in names:
                top = name.partition(".")[0]
                if top and top not in ours and top not in sys.stdlib_module_names:
                    found.add(top)
    return found


CORE = {"msgspec", "numpy", "serial", "zenoh", "tomli_w", "yaml"}


@pytest.mark.parametrize("service", SERVICES)
def test_the_install_hint_of_a_service_names_an_extra_that_brings_the_module(
    service,
):
    extras = set(metadata.metadata("mecanav").get_all("Provides-Extra"))
    for module in sorted(_third_party_imports(service) - CORE):
        hint = install_hint(module, service)
        assert hint.startswith("pip install 'mecanav["), (module, hint)
        extra = hint.removeprefix("pip install 'mecanav[").removesuffix("]'")
        assert extra in extras, (module, hint)
        assert extra in extras_bringing(module), (module, hint)


def test_the_hints_name_the_extras_pyproject_has():
    assert install_hint("websockets", "imu_bridge") == "pip install 'mecanav[imu]'"
    assert install_hint("scipy", "explore") == "pip install 'mecanav[explore]'"
    assert install_hint("gtsam", "slam") == "pip install 'mecanav[slam]'"
    assert install_hint("mcap") == "pip install 'mecanav[record]'"
    assert install_hint("PIL") == "pip install pillow (or any of the extras maps, sim)"
    assert install_hint("no_such_module") == "pip install no_such_module"
    assert "explore" in requirements_by_extra()


def test_run_of_a_service_missing_a_module_names_the_real_extra(monkeypatch, caplog):
    def missing(name: str):
        raise ModuleNotFoundError("No module named 'websockets'", name="websockets")

    monkeypatch.setattr(cli.importlib, "import_module", missing)
    monkeypatch.setattr(cli, "limit_malloc_arenas", lambda arenas: None)
    with caplog.at_level(logging.ERROR):
        assert cli.run_service("imu_bridge", MecanavConfig()) == 2
    assert "pip install 'mecanav[imu]'" in caplog.text
    assert "imu_bridge]" not in caplog.text


def test_no_router_is_said_plainly_without_a_rust_path_or_a_tls_hint():
    settings = ZenohSettings(mode="client", connect=["tcp/127.0.0.1:9"])
    text = session_error(settings, ZENOH_TIMEOUT)
    assert text.startswith("no Zenoh router answers at tcp/127.0.0.1:9")
    assert "waited 10 s" in text
    assert ".rs" not in text and "TLS" not in text


def test_the_tls_hint_comes_only_for_tls_endpoints():
    tls = TlsSettings(root_ca="ca.pem", certificate="a.pem", private_key="a.key")
    settings = ZenohSettings(mode="client", connect=["tls/10.0.0.2:7448"], tls=tls)
    assert "TLS files" in session_error(settings, ZENOH_TIMEOUT)
    peer = ZenohSettings(listen=["tcp/127.0.0.1:9"])
    text = session_error(peer, "Can not create a new TCP listener. at /x/a.rs:1.")
    assert "TLS" not in text and ".rs" not in text
    assert "Can not create a new TCP listener" in text


def test_strict_json_names_an_unknown_field_at_any_depth():
    with pytest.raises(msgspec.ValidationError, match=r"`linaer`.*`\$\.twist`"):
        decode_json_strict(b'{"twist": {"linaer": {"x": 0.2}}}', TwistStamped)
    with pytest.raises(msgspec.ValidationError, match=r"`wieght`.*hypotheses\[1\]"):
        decode_json_strict(
            b'{"hypotheses": [{"weight": 1}, {"wieght": 0.5}]}', Localization
        )
    assert decode_json_strict(b'{"values": {"any key": 1.0}}', Diagnostics).values


def test_the_wire_still_takes_fields_it_does_not_know():
    # Old readers must accept new fields: only what a person types is strict.
    message = msgspec.json.decode(
        b'{"type": "TwistStamped", "twist": {"linear": {"x": 0.2}}, "new": 1}',
        type=TwistStamped,
    )
    assert message.twist.linear.x == 0.2


def test_keys_name_their_near_matches_in_one_line():
    keys = Keys("robot")
    with pytest.raises(KeyNameError, match="did you mean scan") as err:
        keys.resolve("scna")
    assert "\n" not in str(err.value)
    with pytest.raises(KeyNameError, match="did you mean slam/save_map"):
        keys.service("slam/save_mpa")
    assert keys.service("robot/nav/cancel") is keys.cancel
