"""
The MIMU4444 reader (formats/mimu4444.py) on a packet stream built here byte by byte.

Built with struct, independent of the module's own encoder: resynchronisation, checksums,
timestamp unwrapping, scales, saturation, mounting, positions, format detection.
"""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from redundant_imu_fdi import formats
from redundant_imu_fdi.formats import mimu4444 as mm

PACKET = struct.Struct('>BHBI48h')  # header, counter, 0x64, ticks, 8 x (acc xyz, gyro xyz)
WRAP = 1 << 32


def packet(counter: int, ticks: int, acc, gyro, corrupt: bool = False) -> bytes:
    vals = []
    for k in range(8):
        vals += list(acc[k]) + list(gyro[k])
    body = PACKET.pack(0xAA, counter & 0xFFFF, 0x64, ticks % WRAP, *vals)
    s = (sum(body) + (1 if corrupt else 0)) & 0xFFFF
    return body + struct.pack('>H', s)


@pytest.fixture()
def stream():
    """
    30 packets.

    3 stray bytes (one of them 0xAA) first, the tick counter wrapping after packet 9, packet 12
    with a bad checksum, a header pattern inside packet 20's payload, the first 50 bytes of a
    packet (cut by the link) before packet 26, saturated values in packet 5, 40 bytes of a
    truncated packet at the end.
    """
    rng = np.random.default_rng(44)
    n = 30
    acc = rng.integers(-3000, 3000, (n, 8, 3))
    gyro = rng.integers(-500, 500, (n, 8, 3))
    gyro[5, 0] = (32767, -32768, -32767)
    gyro[5, 1] = (32766, -32766, 0)
    acc[5, 2, 0] = 32767
    step = 1_024_000  # 16 ms at 64 MHz
    ticks = WRAP - 9 * step - 123 + step * np.arange(n) + rng.integers(-5, 6, n)
    # payload bytes 0xAA .. 0x64 in packet 20 (acc of IMU 1: bytes 8-13)
    acc[20, 0] = (0xAA00 - 0x10000, 0x0064, 0x0000)  # bytes AA 00 00 64 at packet offsets 8-11
    data = bytes([0x01, 0xAA, 0x07])
    for i in range(n):
        if i == 26:
            data += packet(999, 0, acc[0], gyro[0])[:50]
        data += packet(60_000 + i, int(ticks[i]), acc[i], gyro[i], corrupt=(i == 12))
    data += packet(0, 0, acc[0], gyro[0])[:40]
    keep = np.array([i for i in range(n) if i != 12])
    return data, keep, ticks, acc, gyro


def test_reader_resynchronises_drops_bad_checksums_and_unwraps_time(stream):
    data, keep, ticks, acc, gyro = stream
    d = mm.parse(data)
    assert d.stats.packets == len(keep) == 29
    assert d.stats.first_offset == 3
    # packet 12 and the cut one; the pattern inside packet 20 is not a packet
    assert d.stats.bad_checksum == 2
    assert d.stats.lost_packets == 1  # the counter skips packet 12
    assert d.stats.skipped_bytes == 3 + 106 + 50 + 40
    assert d.stats.backward_steps == 0
    # time: exact tick differences across the wrap, from 0
    expected_t = (ticks[keep] - ticks[keep[0]]) / 64e6
    assert d.t[0] == 0.0
    np.testing.assert_array_equal(d.t, expected_t)
    assert np.all(np.diff(d.t) > 0.015)
    # values: raw times the README's scales, each IMU in its own axes
    np.testing.assert_array_equal(d.gyro, gyro[keep] * math.radians(1 / 16.4))
    np.testing.assert_array_equal(d.accel, acc[keep] * (9.80665 / 2048))
    np.testing.assert_array_equal(d.counter, (60_000 + keep) & 0xFFFF)
    assert d.sample_rate() == pytest.approx(62.5, rel=1e-5)


def test_reader_saturation_mask(stream):
    data, keep, *_ = stream
    d = mm.parse(data)
    k = int(np.flatnonzero(keep == 5)[0])
    assert d.gyro_saturated[k, 0].tolist() == [True, True, True]
    assert d.gyro_saturated[k, 1].tolist() == [False, False, False]  # 32766 is a reading
    assert int(d.gyro_saturated.sum()) == 3
    assert d.accel_saturated[k, 2, 0] and int(d.accel_saturated.sum()) == 1
    # the limit written to the node: raw +-32767 and -32768 at or over it, 32766 under it
    lim = mm.GYRO_SATURATION_LIMIT
    assert 32766 * mm.GYRO_LSB < lim < 32767 * mm.GYRO_LSB
    assert np.array_equal(np.abs(d.gyro) >= lim, d.gyro_saturated)


def test_reader_counts_a_backward_step_and_refuses_garbage():
    z = np.zeros((8, 3), int)
    data = b''.join(
        packet(i, t, z, z) for i, t in enumerate((1000, 1_025_000, 1_024_000, 2_049_000))
    )
    d = mm.parse(data)
    assert d.stats.backward_steps == 1
    np.testing.assert_allclose(
        d.t, np.array([0, 1_024_000, 1_023_000, 2_048_000]) / 64e6, rtol=0, atol=0
    )
    with pytest.raises(mm.Mimu4444Error, match='no valid MIMU4444 packet'):
        mm.parse(bytes(range(256)) * 4)
    with pytest.raises(mm.Mimu4444Error, match='1 header'):
        mm.parse(packet(0, 0, z, z, corrupt=True))


def test_encoder_is_the_inverse_of_the_reader(stream):
    data, keep, ticks, acc, gyro = stream
    d = mm.parse(data)
    again = mm.parse(mm.encode(d.ticks + int(ticks[keep[0]]), gyro[keep], acc[keep], d.counter))
    np.testing.assert_array_equal(again.gyro, d.gyro)
    np.testing.assert_array_equal(again.t, d.t)


def test_mounting_and_positions(tmp_path):
    r = mm.ROTATIONS
    bottom = np.array([[0, -1, 0], [-1, 0, 0], [0, 0, -1]])
    for k in range(8):
        np.testing.assert_array_equal(r[k], np.eye(3) if k % 2 == 0 else bottom)
        np.testing.assert_allclose(r[k] @ r[k].T, np.eye(3))
    # a board rate w reads R_k w in IMU k's axes; board_gyro() turns it back
    w = np.array([0.3, -1.2, 2.0])
    z = np.zeros((8, 3), int)
    g = np.stack([np.rint(r[k] @ w / mm.GYRO_LSB) for k in range(8)]).astype(int)
    d = mm.parse(packet(0, 0, z, g) + packet(1, 1_024_000, z, g))
    np.testing.assert_allclose(d.board_gyro()[0], np.tile(w, (8, 1)), atol=mm.GYRO_LSB)
    # IMU_positions.csv in the shared layout (rows x, y, z; columns IMU 1..8)
    csv_text = (
        'axes, IMU 1, IMU 2, IMU 3, IMU 4, IMU 5, IMU 6, IMU 7, IMU 8\n'
        'x, -0.00945,  -0.00945,  -0.00945,  -0.00945,  0.00945,   0.00945,   0.00945,   0.00945\n'
        'y,  0.00945,   0.00945,  -0.00945,  -0.00945,  0.00945,   0.00945,  -0.00945,  -0.00945\n'
        'z,  0.001,    -0.001,     0.001,    -0.001,    0.001,    -0.001,     0.001,    -0.001\n'
    )
    (tmp_path / 'IMU_positions.csv').write_text(csv_text)
    np.testing.assert_array_equal(mm.read_positions(tmp_path / 'IMU_positions.csv'), mm.POSITIONS)
    moved = mm.POSITIONS.copy()
    moved[3, 2] = 0.5
    rows = ['axes,' + ','.join(f'IMU {k + 1}' for k in range(8))] + \
           [a + ',' + ','.join(repr(float(v)) for v in moved[:, j]) for j, a in enumerate('xyz')]
    (tmp_path / 'IMU_positions.csv').write_text('\n'.join(rows) + '\n')
    (tmp_path / 'data.bin').write_bytes(packet(0, 0, z, g))
    # found beside the file
    np.testing.assert_array_equal(mm.read(tmp_path / 'data.bin').positions, moved)
    (tmp_path / 'bad.csv').write_text('axes, IMU 1\nx, 1\n')
    with pytest.raises(mm.Mimu4444Error, match='bad.csv'):
        mm.read_positions(tmp_path / 'bad.csv')


def test_format_detection_by_content_then_suffix(tmp_path, stream):
    data, *_ = stream
    a = tmp_path / 'recording.dat'  # content decides, whatever the suffix
    a.write_bytes(data)
    assert formats.detect(a).name == 'mimu4444'
    rec = formats.load(a)
    assert rec.format == 'mimu4444' and [s.name for s in rec.imus] == [
        f'imu_{k}' for k in range(1, 9)
    ]
    assert (
        rec.imus[0].channel_names == ('imu1_gx', 'imu1_gy', 'imu1_gz')
        and rec.imus[1].topic == '/imu_2/data'
    )
    b = tmp_path / 'other.txt'
    b.write_bytes(b'time,gx\n0,1\n')
    with pytest.raises(formats.FormatError, match='format not recognised'):
        formats.detect(b)
    c = tmp_path / 'other.bin'  # .bin is MIMU4444's and ArduPilot's; no content test accepts it
    c.write_bytes(b'\xa3\x95' + bytes(500))
    with pytest.raises(
        formats.FormatError, match=r'matching: mimu4444, ardupilot\); give --format'
    ):
        formats.load(c)
    # named: the reader says why
    with pytest.raises(formats.FormatError, match='no valid MIMU4444 packet'):
        formats.load(c, 'mimu4444')
    with pytest.raises(formats.FormatError, match="unknown 'nosuch'"):
        formats.load(a, 'nosuch')
