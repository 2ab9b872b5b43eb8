"""The lab loop on the real stack: sim + base_driver + imu_bridge + fusion.

One lap (~14 m) round the lab's central table and back to the start in real
time (``mecanav bench fusion`` drives three). What CI protects: the fused
``odom`` (Appendix D: wheel twist + phone yaw) comes back within 15 cm of the
start and its path stays within 15 cm RMS of the truth, and it is no worse
than three times the wheel odometry with MPU yaw of the same run (measured
5.2 cm fused, 5.1 cm wheel, 5.0 / 5.7 cm RMS; 8.3 / 4.6 cm on a busier
machine). Not "clearly better than the wheels": on this robot it is not
(the README's Fusion section says why).
A broken time alignment, a wrong frame or a lost input costs metres.
"""

from __future__ import annotations

import pytest

from mecanav import firmware_host
from services.fusion.lab import LoopPlan, run_loop

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(150),
    pytest.mark.skipif(
        not firmware_host.library_path().exists(),
        reason="firmware host library not built (make -C firmware lib)",
    ),
]


def test_fused_odometry_returns_to_the_start_round_the_lab_table(tmp_path):
    result = run_loop(tmp_path, lambda line: None, LoopPlan(laps=1), sim_speed=1.0)
    score = result.score
    assert score.path_m > 12.0  # the robot really went round the table
    fused, wheel = score.fused, score.wheel
    assert fused.return_error_m < 0.15, (fused, wheel)
    assert fused.return_error_m < 3 * wheel.return_error_m + 0.03, (fused, wheel)
    assert fused.path_rmse_m < 0.15, (fused, wheel)
