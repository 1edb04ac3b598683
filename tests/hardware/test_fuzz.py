"""Property tests: on arbitrary bytes the parsers raise HardwareError or nothing else, and
what they decode is what was encoded (values, not only exception types)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from corobot_env.hardware import sirf
from corobot_env.hardware.calibration import RobotConfig
from corobot_env.hardware.emulators.nmea_device import gga_rmc
from corobot_env.hardware.encoders import EncoderCalibration, EncoderCounts, EncoderOdometer
from corobot_env.hardware.errors import HardwareError
from corobot_env.hardware.mip_codec import (
    EULER_AHRS,
    GPS_LLH,
    InsAttitude,
    InsGpsFix,
    MipAck,
    MipField,
    MipParser,
    ack_field,
    build_packet,
    decode_field,
    euler_field,
    llh_field,
    parse_packet,
)
from corobot_env.hardware.nmea_device import Bu353
from corobot_env.hardware.scip import Utm30lx
from corobot_env.hardware.scip_codec import (
    ScanRequest,
    data_lines,
    decode_scan,
    decode_values,
    encode_values,
    info_lines,
    parse_info,
    parse_reply,
    parse_scan_request,
    with_checksum,
)
from corobot_env.hardware.serial_link import LineBuffer

lines = st.lists(st.binary(max_size=80), max_size=8)
scip_chars = st.binary(max_size=70).map(lambda b: bytes(0x30 + (c % 0x40) for c in b))


def only_hardware_errors(fn, *args):
    try:
        return fn(*args)
    except HardwareError:
        return None


@given(lines)
def test_scip_reply_and_info(block):
    reply = only_hardware_errors(parse_reply, block)
    if reply is not None:
        only_hardware_errors(parse_info, reply.body)


@given(st.binary(max_size=40), st.sampled_from([1, 2, 3, 4, 5]))
def test_scip_values(payload, n):
    values = only_hardware_errors(decode_values, payload, n)
    if values is not None:  # only whole 6-bit characters of a real encoding decode
        assert n in (2, 3, 4) and values.shape == (len(payload) // n,)
        assert np.all((values >= 0) & (values < 1 << (6 * n)))
        assert encode_values(values, n) == payload


@given(st.sampled_from([2, 3, 4]), st.data())
def test_scip_values_round_trip(n, data):
    values = data.draw(st.lists(st.integers(0, (1 << (6 * n)) - 1), max_size=30))
    decoded = decode_values(encode_values(values, n), n)
    assert decoded.tolist() == values


@given(st.binary(max_size=30))
def test_scip_scan_request(line):
    req = parse_scan_request(line)
    assert req is None or req.kind in (b"MD", b"MS", b"GD", b"GS", b"ME")


@given(
    st.integers(0, 1080), st.integers(0, 1080), st.integers(0, 99), st.lists(scip_chars, max_size=5)
)
def test_scip_scan_decode(start, end, cluster, body):
    request = ScanRequest(b"MD", start, end, cluster)
    decoded = only_hardware_errors(decode_scan, request, tuple(body))
    if decoded is not None:
        t_ms, values = decoded
        assert 0 <= t_ms < 1 << 24 and values.shape == (request.n_values,)
        assert np.all(values >= 0)


info_keys = st.text(alphabet="ABCDEFGHIJKLMNOPQRSTUVWXYZ", min_size=4, max_size=4)
info_values = st.text(alphabet=st.characters(min_codepoint=0x20, max_codepoint=0x7E), max_size=40)


@given(st.dictionaries(info_keys, info_values, max_size=8))
def test_scip_info_round_trip(pairs):
    # every checksum character, ';' included, must come back as the KEY:value it closes
    body = tuple(info_lines(pairs))
    reply = parse_reply((b"PP", b"00P", *body))
    assert reply.status == "00" and parse_info(reply.body) == pairs


requests = st.builds(
    lambda kind, a, b, cluster: ScanRequest(kind, min(a, b), max(a, b), cluster),
    st.sampled_from([b"MD", b"MS", b"GD", b"GS"]),
    st.integers(0, 1080),
    st.integers(0, 1080),
    st.integers(0, 99),
)


@given(requests, st.integers(0, (1 << 24) - 1), st.data())
def test_scip_scan_decode_round_trip(request, stamp, data):
    top = (1 << (6 * request.n_chars)) - 1
    values = data.draw(
        st.lists(st.integers(0, top), min_size=request.n_values, max_size=request.n_values)
    )
    body = (
        with_checksum(encode_values([stamp], 4)),
        *data_lines(encode_values(values, request.n_chars)),
    )
    t_ms, decoded = decode_scan(request, body)
    assert t_ms == stamp and decoded.tolist() == values


@given(st.integers(0, (1 << 24) - 1), st.integers(0, 2**32 - 1))
def test_scip_driver_decodes_a_whole_scan_to_its_ranges(stamp, seed):
    lidar = Utm30lx("loop://")
    lidar._stream = ScanRequest(b"MD", 0, 1080, 1)
    rng = np.random.default_rng(seed)  # error codes, valid ranges and beyond DMAX, mixed
    mm = rng.choice([0, 1, 19, 20, 21, 59_999, 60_000, 65_533], 1081)
    mm = np.where(rng.random(1081) < 0.5, rng.integers(0, 70_000, 1081), mm)
    mm = np.minimum(mm, (1 << 18) - 1)
    body = [with_checksum(encode_values([stamp], 4)), *data_lines(encode_values(mm, 3))]
    scan = lidar._data_block([b"MD0000108001000", b"99b", *body])
    assert scan is not None and scan.device_ms == stamp and scan.raw.tolist() == mm.tolist()
    valid = (mm >= 20) & (mm < round(lidar.parameters.range_max_m * 1000))
    assert scan.valid.tolist() == valid.tolist()
    np.testing.assert_array_equal(scan.ranges_m[valid], mm[valid] / 1000.0)
    assert np.all(scan.ranges_m[~valid] == lidar.parameters.range_max_m)


@given(st.lists(st.one_of(st.binary(max_size=70), scip_chars), max_size=6))
def test_scip_driver_data_blocks(block):
    lidar = Utm30lx("loop://")
    lidar._stream = ScanRequest(b"MD", 0, 1080, 1)
    head = [b"MD0000108001000", b"99b"]
    for candidate in (block, head + block):
        scan = only_hardware_errors(lidar._data_block, candidate)
        assert scan is None or scan.ranges_m.shape == (1081,)


@given(st.lists(st.binary(max_size=300), max_size=6))
def test_line_buffer(chunks):
    buf = LineBuffer(max_line=256)
    for chunk in chunks:
        buf.feed(chunk)
        while (line := buf.pop()) is not None:
            assert b"\n" not in line


@given(st.lists(st.binary(max_size=120), max_size=6))
def test_mip_parser_never_raises(chunks):
    parser = MipParser()
    for chunk in chunks:
        for fields in parser.feed(b"\x75\x65" + chunk if chunk[:1] == b"\x00" else chunk):
            for field in fields:
                only_hardware_errors(decode_field, field, 0)


packets = st.lists(
    st.tuples(
        st.integers(0, 255),
        st.lists(st.tuples(st.integers(0, 255), st.binary(max_size=20)), max_size=4),
    ),
    min_size=1,
    max_size=5,
)


@given(packets, st.binary(max_size=30).map(lambda b: b.replace(b"\x75", b"")), st.data())
def test_mip_parser_returns_every_packet_of_a_chunked_stream(sent, garbage, data):
    stream = garbage + b"".join(build_packet(d, fields) for d, fields in sent)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=6)))
    parser, got = MipParser(), []
    for a, b in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        got += parser.feed(stream[a:b])
    want = [[MipField(d, desc, payload) for desc, payload in fields] for d, fields in sent]
    assert got == want and parser.packets == len(sent) and parser.garbage_bytes == len(garbage)


@given(st.binary(max_size=80))
def test_mip_packet(raw):
    fields = only_hardware_errors(parse_packet, b"\x75\x65" + raw)
    if fields is not None:  # a packet that parses is exactly what build_packet makes of it
        desc_set = raw[0]
        assert all(f.desc_set == desc_set for f in fields)
        rebuilt = build_packet(desc_set, [(f.descriptor, f.data) for f in fields])
        assert rebuilt == b"\x75\x65" + raw


finite32 = st.floats(-3.0, 3.0, width=32)


@given(st.tuples(finite32, finite32, finite32), st.integers(0, 2**62))
def test_mip_euler_round_trip(rpy, t_ns):
    (fields,) = [parse_packet(build_packet(EULER_AHRS[0], [euler_field(rpy)]))]
    att = decode_field(fields[0], t_ns)
    assert isinstance(att, InsAttitude) and att.t_ns == t_ns and att.field == EULER_AHRS
    assert att.rpy.tolist() == list(rpy)  # float32 values survive exactly


@given(st.floats(-90, 90), st.floats(-180, 180), st.floats(-500, 9000), st.integers(0, 0x1F))
def test_mip_llh_round_trip(lat, lon, height, flags):
    field = MipField(GPS_LLH[0], *llh_field(lat, lon, height, height - 47.0, flags=flags))
    fix = decode_field(field, 7)
    assert isinstance(fix, InsGpsFix) and fix.valid_flags == flags
    assert fix.has_position == bool(flags & 1)
    if fix.has_position:
        assert (fix.lat_deg, fix.lon_deg) == (lat, lon)
    else:  # flagged invalid reads NaN, never a zero that looks like a position
        assert math.isnan(fix.lat_deg) and math.isnan(fix.lon_deg)


@given(st.integers(0, 255), st.integers(0, 255), st.integers(0, 255))
def test_mip_ack_round_trip(desc_set, command, error):
    ack = decode_field(MipField(desc_set, *ack_field(command, error)), 0)
    assert ack == MipAck(desc_set, command, error)


@given(st.sampled_from([0x80, 0x81, 0x82, 0x01, 0x0C]), st.integers(0, 255), st.binary(max_size=60))
def test_mip_fields(desc_set, descriptor, data):
    record = only_hardware_errors(decode_field, MipField(desc_set, descriptor, data), 0)
    if isinstance(record, InsAttitude):  # the three big-endian floats, as sent
        assert list(record.rpy) == list(struct.unpack(">fff", data[:12]))
    elif isinstance(record, InsGpsFix):
        assert record.valid_flags == struct.unpack(">H", data[-2:])[0]
    elif isinstance(record, MipAck):
        assert (record.command, record.error) == (data[0], data[1]) and len(data) == 2


nmea_body = st.text(alphabet=",.0123456789NSEWAVM-", max_size=70)


@given(st.sampled_from(["GPGGA", "GPRMC", "GPGSA", "GNGGA", "PSRF"]), nmea_body)
def test_nmea_lines(kind, fields):
    body = f"{kind},{fields}"
    check = 0
    for ch in body.encode():
        check ^= ch
    gps = Bu353("loop://")
    for line in (f"${body}*{check:02X}".encode(), f"${body}".encode()):
        fix = only_hardware_errors(gps.parse_line, line, 0)
        assert fix is None or (-90 <= fix.lat_deg <= 90 and (fix.lat_deg, fix.lon_deg) != (0, 0))


@given(
    st.floats(-89.9, 89.9),
    st.floats(-179.9, 179.9),
    st.floats(-400.0, 9000.0),
    st.floats(0.0, 86_399.0),
)
def test_nmea_fix_decodes_to_the_position_sent(lat, lon, height, t_s):
    assume(abs(lat) >= 1e-5 or abs(lon) >= 1e-5)  # 0°/0° is the receivers' no-fix placeholder
    gps = Bu353("loop://")
    gga = gga_rmc(t_s, (lat, lon, height)).split(b"\r\n")[0]
    fix = gps.parse_line(gga, 5)
    assert fix is not None and fix.t_ns == 5 and fix.hdop == 1.1 and fix.num_sats == 8
    assert abs(fix.utc_tod_ns / 1e9 - t_s) <= 0.0005 + 1e-9  # hhmmss.sss
    assert abs(fix.alt_m - (height + 23.7)) <= 0.05 + 1e-9  # MSL to 0.1 m + the geoid 23.7 m
    # ddmm.mmmm: 1e-4 arc-minute, under 0.2 m of latitude
    assert abs(fix.lat_deg - lat) <= 1e-4 / 60 * 0.51 + 1e-12
    assert abs(fix.lon_deg - lon) <= 1e-4 / 60 * 0.51 + 1e-12


@given(st.binary(max_size=120))
def test_nmea_garbage_and_sirf(raw):
    assert Bu353("loop://").parse_line(raw, 0) is None or raw.startswith(b"$")
    assert all(isinstance(p, bytes) for p in sirf.find_frames(raw))


tables = st.sampled_from(["name", "encoders", "motors", "safety", "max_age_s", "x"])
values = st.one_of(
    st.integers(),
    st.text(max_size=5),
    st.dictionaries(st.text(max_size=20), st.integers(-5, 20000)),
)


@given(st.dictionaries(tables, values))
def test_robot_config_from_anything(data):
    only_hardware_errors(RobotConfig.from_dict, data)


@given(
    st.lists(
        st.tuples(
            st.integers(-(10**12), 10**12),
            st.integers(-(2**40), 2**40),
            st.integers(-(2**40), 2**40),
        ),
        max_size=8,
    )
)
def test_odometer_on_arbitrary_readings(readings):
    odo = EncoderOdometer(EncoderCalibration())
    for t, left, right in readings:
        rec = odo.update(EncoderCounts(t, left, right))
        assert rec is None or rec.valid or rec.problem


def test_fuzz_helpers_really_raise_other_errors():
    with pytest.raises(ZeroDivisionError):
        only_hardware_errors(lambda: 1 / 0)
