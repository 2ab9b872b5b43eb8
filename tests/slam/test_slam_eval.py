"""``mecanav eval relations``: the relations metric (Kümmerle et al. 2009) on a
trajectory with a known error, and on the Intel odometry the datasets README
scores."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mecanav.cli import main
from mecanav.se2 import compose
from services.slam.core import Trajectory
from services.slam.datasets import find_datasets, read_carmen
from services.slam.replay import write_tum

DATASETS = find_datasets()
STEP_TRUE = np.array([1.0, 0.0, 0.0])
STEP_EST = np.array([1.1, 0.0, 0.02])  # 10 cm long and 0.02 rad left per step


def _stamp(k: int) -> str:
    return f"{1000 + k}.{k * 1000:06d}"


def _files(tmp_path, n: int = 11):
    """A trajectory of n steps of STEP_EST; relations k→k+1 say STEP_TRUE for
    even k and STEP_EST (no error) for odd k."""
    poses = [np.zeros(3)]
    for _ in range(n - 1):
        poses.append(compose(poses[-1], STEP_EST))
    stamps = np.array([int(_stamp(k).replace(".", "")) * 1000 for k in range(n)])
    write_tum(tmp_path / "est.tum", Trajectory(stamps, np.array(poses)))
    lines = ["# t1 t2 x y z roll pitch yaw\n"]
    for k in range(n - 1):
        x, y, yaw = STEP_TRUE if k % 2 == 0 else STEP_EST
        lines.append(f"{_stamp(k)} {_stamp(k + 1)} {x} {y} 0 0 0 {yaw}\n")
    (tmp_path / "rel").write_text("".join(lines))
    return tmp_path / "rel", tmp_path / "est.tum"


def test_a_known_step_error_gives_its_closed_form_mean_and_std(tmp_path, capsys):
    rel, traj = _files(tmp_path)
    assert main(["eval", "relations", str(rel), str(traj), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    # E = STEP_EST · STEP_TRUE⁻¹ = (1.1 - cos 0.02, -sin 0.02, 0.02) on the
    # five even steps, zero on the five odd ones.
    e_t = math.hypot(1.1 - math.cos(0.02), math.sin(0.02))
    e_r = math.degrees(0.02)
    errors_t = np.array([e_t, 0.0] * 5)
    errors_r = np.array([e_r, 0.0] * 5)
    assert got["count"] == 10 and got["skipped"] == 0
    assert got["trans_mean_m"] == pytest.approx(e_t / 2, abs=2e-6)
    assert got["trans_std_m"] == pytest.approx(errors_t.std(ddof=1), abs=2e-6)
    assert got["rot_mean_deg"] == pytest.approx(e_r / 2, abs=1e-4)
    assert got["rot_std_deg"] == pytest.approx(errors_r.std(ddof=1), abs=1e-4)
    assert got["trans_sq_mean_m2"] == pytest.approx(e_t**2 / 2, abs=1e-6)
    assert got["rot_sq_std_deg2"] == pytest.approx((errors_r**2).std(ddof=1), 1e-4)


def test_the_text_report_gives_mean_and_std_of_errors_and_squares(tmp_path, capsys):
    rel, traj = _files(tmp_path)
    assert main(["eval", "relations", str(rel), str(traj)]) == 0
    out = capsys.readouterr().out
    assert "relations: 10 scored, 0 outside the trajectory" in out
    assert "translation: 0.0511 ± 0.0539 m" in out
    assert "rotation:    0.573 ± 0.604°" in out
    assert "squared" in out


def test_a_trajectory_that_misses_every_relation_is_an_error(tmp_path, capsys):
    rel, _ = _files(tmp_path)
    other = tmp_path / "other.tum"
    other.write_text("5.0 0 0 0 0 0 0 1\n6.0 1 0 0 0 0 0 1\n")
    assert main(["eval", "relations", str(rel), str(other)]) == 2
    assert main(["eval", "relations", str(rel), str(tmp_path / "none.tum")]) == 2


@pytest.mark.skipif(
    not (DATASETS / "intel" / "intel.relations").exists(),
    reason=f"no Intel relations at {DATASETS}/intel (shared/datasets beside the repo)",
)
def test_intel_raw_odometry_scores_what_the_datasets_readme_says(tmp_path, capsys):
    """The datasets README: raw odometry alone scores about 7.4 m / 39° on
    Intel, over its 2984 relations."""
    log = read_carmen(DATASETS / "intel" / "intel.recon.clf.gz")
    write_tum(tmp_path / "odom.tum", Trajectory(log.stamps_ns, log.odom_xyyaw))
    rel = DATASETS / "intel" / "intel.relations"
    assert (
        main(["eval", "relations", str(rel), str(tmp_path / "odom.tum"), "--json"]) == 0
    )
    got = json.loads(capsys.readouterr().out)
    assert got["count"] == 2984 and got["skipped"] == 0
    assert got["trans_mean_m"] == pytest.approx(7.4, abs=0.05)
    assert got["rot_mean_deg"] == pytest.approx(39.0, abs=0.5)
