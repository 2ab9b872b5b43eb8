"""The stack harness: services come alive on their own router, a crash is loud."""

from __future__ import annotations

import pytest

from harness.stack import Part, Stack, StackError

pytestmark = pytest.mark.slow


def test_services_come_alive_and_a_dead_one_is_reported_with_its_log(tmp_path):
    with Stack([Part("fusion")], log_dir=tmp_path, start_timeout_s=60) as stack:
        assert "robot/alive/fusion" in stack.node.alive()
        stack._children["fusion"].kill()
        stack._children["fusion"].wait()
        with pytest.raises(StackError, match="fusion exited with code -9"):
            stack.check()
    assert (tmp_path / "fusion.log").read_text()


def test_a_service_that_cannot_start_fails_the_stack_with_its_reason(tmp_path):
    bad = tmp_path / "robot.toml"
    bad.write_text("[fusion]\nfrequency = -5\n")
    with pytest.raises(
        StackError, match=r"exited with code 2[\s\S]*\$\.fusion\.frequency"
    ):
        with Stack([Part("fusion")], log_dir=tmp_path, config=bad, start_timeout_s=30):
            pass
