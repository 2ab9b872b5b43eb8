"""Unwrapping the Due's 32-bit micros() clock."""

from __future__ import annotations

from services.base_driver.core.timebase import MicrosUnwrapper


def test_micros_unwrap_across_the_32_bit_wrap_and_survive_a_reset() -> None:
    u = MicrosUnwrapper()
    assert u.update(2**32 - 10_000) == (2**32 - 10_000) * 1000
    assert u.update(10_000) == (2**32 + 10_000) * 1000
    assert u.update(5_000) == (2**32 + 10_000) * 1000  # firmware restarted
    assert u.resets == 1
    assert u.update(25_000) == (2**32 + 30_000) * 1000
