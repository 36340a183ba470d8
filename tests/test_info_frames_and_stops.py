"""``mapmgr info`` warns about a sensor topic that stops mid-log and about a sensor frame with no
TF to the base frame (issue 12), on bags written in tmp_path; and stays quiet on the sample logs,
whose mounts are all in /tf_static and whose topics run to the end."""
from __future__ import annotations

import pytest

from readers.info import log_info
from tests.support import roslogs as rl
from tests.support.mapmgr_cli import mapmgr
from tests.support.paths import SAMPLE_LOGS
from tests.support.roslogs import Msg

S = 10**9
T0 = 1_600_000_000 * S


def _bag(tmp_path, *, scan_until_s: float = 30.0, laser_frame: str = "laser", mount: bool = True):
    """30 s of 10 Hz odometry (odom -> base_link), a 10 Hz scan until ``scan_until_s``, and the
    base_link -> laser mount in /tf_static when ``mount``."""
    msgs = [Msg("/odom", "nav_msgs/msg/Odometry", T0 + k * S // 10, lambda s, k=k: rl.odometry(
        s, T0 + k * S // 10, (k * 0.01, 0, 0), (0, 0, 0, 1))) for k in range(301)]
    msgs += [Msg("/scan", "sensor_msgs/msg/LaserScan", T0 + k * S // 10, lambda s, k=k: rl.laser_scan(
        s, T0 + k * S // 10, laser_frame, [1.0, 2.0])) for k in range(int(scan_until_s * 10) + 1)]
    if mount:
        msgs.append(Msg("/tf_static", "tf2_msgs/msg/TFMessage", T0, lambda s: rl.tf_message(
            s, [rl.transform_stamped(s, T0, "base_link", "laser", (0.3, 0, 0.2))])))
    return rl.write_ros1(tmp_path / "log.bag", sorted(msgs, key=lambda m: m.log_time_ns))


def _ours(warnings) -> list[str]:
    return [w for w in warnings if " stops " in w or "has no TF" in w]


def test_a_whole_log_with_its_mount_has_no_warning(tmp_path):
    assert _ours(log_info(_bag(tmp_path)).warnings) == []


def test_a_scan_that_stops_mid_log(tmp_path):
    (w,) = _ours(log_info(_bag(tmp_path, scan_until_s=12.0)).warnings)
    assert w == ("topic /scan stops 18.0 s before the log ends (its last message at 12.0 s of 30.0 s, "
                 "at 10.0 Hz before): nothing after that has its data")


def test_a_short_pause_at_the_end_is_not_a_stop(tmp_path):
    # 1.5 s of silence is under both limits (2 s, and 20 periods of a 10 Hz topic)
    assert _ours(log_info(_bag(tmp_path, scan_until_s=28.5)).warnings) == []


@pytest.mark.parametrize("frame, mount", [("laser", False), ("front_laser", True)])
def test_a_sensor_frame_with_no_tf_to_the_base(frame, mount, tmp_path):
    (w,) = _ours(log_info(_bag(tmp_path, laser_frame=frame, mount=mount)).warnings)
    assert w.startswith(f"topic /scan: frame '{frame}' has no TF to the base frame 'base_link': the "
                        f"sensor's mount is unknown")
    assert f"base_link -> {frame} transform" in w


def test_mapmgr_info_prints_them(tmp_path):
    r = mapmgr("info", _bag(tmp_path, scan_until_s=12.0, mount=False))
    assert r.returncode == 0, r.stderr
    assert "  - topic /scan stops 18.0 s before the log ends" in r.stdout
    assert "  - topic /scan: frame 'laser' has no TF to the base frame 'base_link'" in r.stdout


@pytest.mark.parametrize("name", ["campus.mcap", "corridor.mcap"])
def test_the_sample_logs_have_neither(name):
    assert _ours(log_info(SAMPLE_LOGS / name).warnings) == []
