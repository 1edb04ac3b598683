"""SCIP 2.0: codec vs. the spec's examples and real device bytes, driver vs. the emulator."""

from __future__ import annotations

import numpy as np
import pytest
from hw_helpers import DevicePort, serve
from hypothesis import given
from hypothesis import strategies as st

from corobot_env.hardware.emulators.scip_device import ScipDevice, ScipFaults
from corobot_env.hardware.errors import HardwareError
from corobot_env.hardware.scip import UTM30LX, ScipConfig, ScipParameters, Utm30lx
from corobot_env.hardware.scip_codec import (
    ScanRequest,
    checksum,
    data_lines,
    decode_scan,
    decode_values,
    encode_values,
    parse_info,
    parse_reply,
    parse_scan_request,
    ranges_from_mm,
    status_text,
    with_checksum,
)

STEPS = np.arange(1081)


def ramp(t: float) -> np.ndarray:
    """1.000 m at step 0 rising 7 mm per step (so every value differs)."""
    return 1.0 + 0.007 * STEPS


# -- codec ---------------------------------------------------------------------------------
def test_checksums_of_status_lines_match_the_spec():
    assert chr(checksum(b"00")) == "P"
    assert chr(checksum(b"99")) == "b"
    assert with_checksum(b"00") == b"00P"


def test_spec_encoding_examples():
    # SCIP 2.0 spec section 6: 1234 -> "CB" (2 chars), 5432 -> "1Dh" (3), 16000000 -> "m2@0" (4)
    assert encode_values([1234], 2) == b"CB"
    assert encode_values([5432], 3) == b"1Dh"
    assert encode_values([16_000_000], 4) == b"m2@0"
    assert decode_values(b"CB", 2).tolist() == [1234]
    assert decode_values(b"m2@0", 4).tolist() == [16_000_000]


def test_real_utm30lx_ew_pp_reply_parses():
    # PP body lines as printed by a UTM-30LX-EW (checksum over KEY:value, ';' excluded)
    body = (
        b"MODL:UTM-30LX-EW;I",
        b"DMIN:23;7",
        b"DMAX:60000;J",
        b"ARES:1440;^",
        b"AMIN:0;?",
        b"AMAX:1080;Z",
        b"AFRT:540;0",
        b"SCAN:2400;U",
    )
    params = ScipParameters.from_info(parse_info(body))
    assert params == ScipParameters("UTM-30LX-EW", 23, 60000, 1440, 0, 1080, 540, 2400)
    assert params.scan_period_s == pytest.approx(0.025)


def test_bad_checksum_in_parameter_line_raises():
    with pytest.raises(HardwareError, match="bad checksum"):
        parse_info((b"DMIN:23;8",))


@given(st.lists(st.integers(0, (1 << 18) - 1), min_size=1, max_size=200), st.sampled_from([3]))
def test_encode_decode_round_trip(values, n):
    assert decode_values(encode_values(values, n), n).tolist() == values


def test_scan_values_straddle_64_character_lines():
    request = ScanRequest(b"MD", 0, 1080, 1)
    mm = (1000 + 7 * STEPS).astype(np.int64)
    lines = data_lines(encode_values(mm, 3))
    assert [len(x) for x in lines[:-1]] == [65] * 50 and len(lines[-1]) == 3243 - 50 * 64 + 1
    stamp = with_checksum(encode_values([123456], 4))
    t_ms, values = decode_scan(request, (stamp, *lines))
    assert t_ms == 123456 and np.array_equal(values, mm)


def test_error_codes_and_out_of_range_are_invalid_with_range_max():
    mm = np.array([1, 2, 3, 4, 5, 19, 20, 23, 59_999, 60_000, 65_000])
    ranges, valid = ranges_from_mm(mm, 60.0)
    assert valid.tolist() == [False] * 6 + [True] * 3 + [False] * 2
    assert np.all(ranges[~valid] == 60.0) and ranges[6] == 0.020


def test_step_angles_follow_design_scan_order():
    angles = np.degrees(UTM30LX.step_angles())
    assert angles.shape == (1081,)
    np.testing.assert_allclose(angles, -135.0 + 0.25 * STEPS, atol=1e-9)
    assert angles[540] == 0.0 and angles[0] < 0  # step 0 on the robot's right (ROS: negative)


def test_scan_request_round_trip_and_malformed():
    req = ScanRequest(b"MD", 44, 725, 1, 0, 0, b"tag")
    assert req.encode() == b"MD0044072501000;tag\n"
    assert parse_scan_request(req.encode()[:-1]) == req
    assert parse_scan_request(b"MD00440725") is None
    assert parse_scan_request(b"GD0000108001") == ScanRequest(b"GD", 0, 1080, 1)


def test_status_texts():
    assert status_text("0E") == "undefined command"
    assert "hardware" in status_text("55")
    with pytest.raises(HardwareError, match="bad checksum"):
        parse_reply([b"VV", b"00Q"])
    with pytest.raises(HardwareError, match="status line"):
        parse_reply([b"VV", b"0P"])


# -- driver against the emulator -----------------------------------------------------------
@pytest.mark.parametrize("kind", ["pty", "tcp"])
def test_stream_decodes_the_emulated_scene_exactly(kind):
    with serve(ScipDevice(ramp), kind, split_writes=True) as server, Utm30lx(server.url) as lidar:
        assert lidar.version["PROT"] == "SCIP 2.0"
        assert lidar.parameters == UTM30LX
        lidar.start()
        scans = [lidar.read() for _ in range(4)]
    assert all(s is not None for s in scans)
    for scan in scans:
        np.testing.assert_allclose(scan.ranges_m, ramp(0.0), atol=5e-4)
        assert scan.valid.all()
    stamps = np.diff([s.device_ms for s in scans])
    assert np.all(stamps > 0) and 20 <= stamps.mean() <= 250  # 25 ms scans; a loaded host lags
    assert lidar.stats.bad_blocks == 0 and lidar.stats.scans == 4


def test_wall_on_the_right_reads_on_the_right_through_the_emulator():
    angles = UTM30LX.step_angles()  # ROS: left positive
    # a wall 1 m to the right (y = -1 in ROS body axes), nothing on the left
    with np.errstate(divide="ignore"):
        wall = np.where(np.sin(angles) < -0.2, -1.0 / np.sin(angles), np.inf)
    with serve(ScipDevice(lambda t: wall)) as server, Utm30lx(server.url) as lidar:
        scan = lidar.scan_once()
    assert scan.valid[:540].sum() > 300 and not scan.valid[541:].any()
    right = int(np.argmin(np.abs(angles + np.pi / 2)))
    assert right == 180 and scan.ranges_m[right] == pytest.approx(1.0, abs=1e-3)


def test_gd_switches_the_laser_on_and_sector_steps_outside_are_invalid():
    config = ScipConfig(first_step=100, last_step=200, cluster=3)
    with serve(ScipDevice(ramp)) as server, Utm30lx(server.url, config=config) as lidar:
        scan = lidar.scan_once()
    assert not scan.valid[:100].any() and not scan.valid[201:].any()
    # cluster 3: each value is the nearest of its 3 steps
    np.testing.assert_allclose(scan.ranges_m[100:103], ramp(0)[100], atol=5e-4)
    assert scan.raw[99] == -1


def test_unknown_command_status_and_geometry_check():
    with serve(ScipDevice(ramp)) as server, Utm30lx(server.url) as lidar:
        assert lidar.request(b"XX").status == "0E"
        assert lidar.state()["LASR"] == "OFF"
    odd = ScipParameters("URG-04LX", 20, 5600, 1024, 44, 725, 384, 600)
    with (
        serve(ScipDevice(lambda t: np.ones(682), parameters=odd)) as server,
        pytest.raises(HardwareError, match=r"not DESIGN\.md's 1081-step scan order"),
    ):
        Utm30lx(server.url).open()


def test_bad_checksums_are_dropped_and_the_stream_recovers():
    faults = ScipFaults(bad_checksum_every=2)
    with serve(ScipDevice(ramp, faults=faults)) as server, Utm30lx(server.url) as lidar:
        lidar.start()
        scans = [lidar.read() for _ in range(3)]
    assert all(s is not None for s in scans)
    assert lidar.stats.bad_blocks >= 2 and "bad checksum" in lidar.stats.errors[-1]
    for scan in scans:
        np.testing.assert_allclose(scan.ranges_m, ramp(0.0), atol=5e-4)


def test_garbage_bytes_before_blocks_are_skipped():
    device = ScipDevice(ramp, faults=ScipFaults(garbage_every=2, seed=3))
    with serve(device, garbage_period_s=0.03, seed=5) as server, Utm30lx(server.url) as lidar:
        lidar.start()
        scans = [lidar.read() for _ in range(6)]
    assert all(s is not None for s in scans) and device.scans_sent >= 6
    for scan in scans:
        np.testing.assert_allclose(scan.ranges_m, ramp(0.0), atol=5e-4)


def test_garbage_inside_a_data_line_drops_only_that_scan():
    sent = {"blocks": 0}

    def corrupt_second_scan(data: bytes) -> bytes:
        if data.startswith(b"MD") and b"99b" in data:
            sent["blocks"] += 1
            if sent["blocks"] == 2:
                return data[:300] + b"\x07garbage\x00" + data[300:]
        return data

    port = DevicePort(ScipDevice(ramp), mutate=corrupt_second_scan)
    with Utm30lx("emulated://utm", opener=port) as lidar:
        lidar.start()
        scans = [lidar.read() for _ in range(3)]
    assert all(s is not None for s in scans) and lidar.stats.bad_blocks == 1
    assert "bad checksum" in lidar.stats.errors[0]
    assert np.diff([s.device_ms for s in scans]).tolist() == [50, 25]  # scan 2 of 4 dropped


def test_disconnect_is_recovered_by_reconnecting_and_restarting_the_stream():
    faults = ScipFaults(disconnect_after=3)
    config = ScipConfig(reconnect_delay_s=0.05)
    with serve(ScipDevice(ramp, faults=faults), "tcp") as server:
        with Utm30lx(server.url, config=config) as lidar:
            lidar.start()
            scans = [lidar.read() for _ in range(6)]
        assert server.connections == 2
    assert all(s is not None for s in scans)
    assert lidar.stats.reconnects == 1 and lidar.link.reconnects == 1


def test_frozen_sensor_raises_a_clear_error():
    faults = ScipFaults(freeze_after=2)
    with serve(ScipDevice(ramp, faults=faults)) as server, Utm30lx(server.url) as lidar:
        lidar.start()
        assert lidar.read() is not None and lidar.read() is not None

        def read_ten() -> None:
            for _ in range(10):
                lidar.read()

        with pytest.raises(HardwareError, match=r"frozen: time stamp \d+ ms repeated"):
            read_ten()


def test_device_time_unwraps_past_24_bits():
    # The in-process port advances the device's clock per read, not with the wall clock, so
    # the first scans always come before the timer wraps and the later ones after it (over a
    # served pty a loaded host could start reading after the wrap and never see it).
    device = ScipDevice(ramp, start_ms=(1 << 24) - 60)
    with Utm30lx("emulated://utm", opener=DevicePort(device)) as lidar:
        lidar.start()
        stamps = [lidar.read().device_ms for _ in range(6)]
    assert stamps[0] < 1 << 24 < stamps[-1]
    steps = np.diff(stamps)
    assert np.all((steps >= 20) & (steps <= 30))  # one 25 ms scan period each, no 2^24 jump


def test_read_before_start_and_no_device():
    with (
        serve(ScipDevice(ramp)) as server,
        Utm30lx(server.url) as lidar,
        pytest.raises(HardwareError, match="before start"),
    ):
        lidar.read()
    with pytest.raises(HardwareError, match="cannot open /dev/nonexistent-hokuyo"):
        Utm30lx("/dev/nonexistent-hokuyo").open()


def test_emulator_answers_ms_with_two_character_values():
    device = ScipDevice(ramp)
    device.receive(b"BM\n", 0.0)
    block = device.receive(b"GS0000108001\n", 0.1).split(b"\n\n")[0].split(b"\n")
    reply = parse_reply(block)
    _, values = decode_scan(ScanRequest(b"GS", 0, 1080, 1), reply.body)
    assert values.max() == 4095 and values[0] == 1000  # 2 characters: 4095 mm at most
