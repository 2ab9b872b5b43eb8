"""The lab loop on the real stack: sim + base_driver + imu_bridge + lidar + fusion.

One lap (~14 m) round the lab's central table and back to the start in real
time (``mecanav bench fusion`` drives three), on ``config/sim.toml``:
Appendix D (wheel twist + phone yaw) and the lidar's scan odometry. What CI
protects: the fused ``odom`` comes back within 6 cm of the start and its
path stays within 5 cm RMS of the truth and under half the wheel
odometry's; Appendix D alone (the same run's wheels and phone replayed
without the lidar) within 15 cm; and the matcher aligns nearly every scan.
Measured on a quiet machine: fused 1.8 cm back at the start (1.4 cm RMS),
Appendix D alone 3.8 cm (6.2), wheel odometry with MPU yaw 4.9 cm (6.9);
369 of 372 scans matched. A broken time alignment, a wrong frame, a lost
input or a matcher that drifts costs far more.
"""

from __future__ import annotations

import pytest

from harness.fusion.lab import LoopPlan, run_loop

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(150),
    pytest.mark.needs_firmware,
]


def test_fused_odometry_returns_to_the_start_round_the_lab_table(tmp_path):
    result = run_loop(tmp_path, lambda line: None, LoopPlan(laps=1), sim_speed=1.0)
    score = result.score
    assert score.path_m > 12.0  # the robot really went round the table
    fused, wheel = score.fused, score.wheel
    assert fused.return_error_m < 0.06, (fused, wheel)
    assert fused.path_rmse_m < 0.05, (fused, wheel)
    assert fused.path_rmse_m < 0.5 * wheel.path_rmse_m, (fused, wheel)
    assert score.without_lidar.return_error_m < 0.15, score.without_lidar
    scans = score.scan
    assert scans["scan.matched"] >= 0.9 * scans["scan.received"], scans
