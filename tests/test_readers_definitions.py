"""Message definitions carried by a log must be closed: every type they use is defined and none
contains itself. Otherwise rosbags fails on the first message with a KeyError or a
RecursionError; mapmgr says which type is wrong when it opens the log."""
from __future__ import annotations

import pytest
from rosbags.rosbag1 import Writer

from readers.core.errors import LogFormatError
from readers.open import open_log

T0 = 1_700_000_000_000_000_000


def _bag(path, msgtype: str, msgdef: str):
    with Writer(path) as w:
        conn = w.add_connection("/x", msgtype, msgdef=msgdef, md5sum="0" * 32)
        w.write(conn, T0, b"\x00\x00\x00\x00")
    return path


def test_a_definition_using_an_undefined_type(tmp_path):
    path = _bag(tmp_path / "u.bag", "sensor_msgs/msg/LaserScan",
                "std_msgs/Headr header\nfloat32 angle_min\n")
    with pytest.raises(LogFormatError, match=r"definition of 'sensor_msgs/msg/LaserScan' uses "
                                             r"'std_msgs/msg/Headr', which the log does not "
                                             r"define"):
        with open_log(path) as log:
            list(log)


def test_a_definition_that_contains_itself(tmp_path):
    path = _bag(tmp_path / "c.bag", "sensor_msgs/msg/LaserScan",
                "float32 angle_min\nsensor_msgs/LaserScan inner\n")
    with pytest.raises(LogFormatError, match=r"contains itself \(sensor_msgs/msg/LaserScan -> "
                                             r"sensor_msgs/msg/LaserScan\)"):
        with open_log(path) as log:
            list(log)
