"""The marker datagram: round trips, each kind of malformed datagram, and a parser fuzz."""

from collections import Counter
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from spot_gripper.phasespace.datagram import (
    HEADER_SIZE,
    MAX_MARKERS_PER_DATAGRAM,
    BadMagicError,
    BadVersionError,
    DatagramError,
    MarkerFrame,
    SizeMismatchError,
    TooManyMarkersError,
    TruncatedDatagramError,
    decode,
    encode,
)


def frame_of(count, frame=7, time_us=1_234_567, seed=0):
    rng = np.random.default_rng(seed)
    return MarkerFrame.build(frame, time_us, rng.integers(0, 2**32, count, dtype=np.uint32),
                             rng.uniform(-1, 20, count), rng.uniform(-5e3, 5e3, (count, 3)))


def test_layout_matches_the_design_byte_for_byte():
    frame = MarkerFrame.build(0x0102030405060708, -5, [9], [2.5], [[1.0, -2.0, 3.5]])
    data = encode(frame)
    expected = (b'SPMK' + struct.pack('<HHQq', 1, 1, 0x0102030405060708, -5)
                + struct.pack('<Iffff', 9, 2.5, 1.0, -2.0, 3.5))
    assert data == expected
    assert HEADER_SIZE == 24 and len(data) == 24 + 20


@pytest.mark.parametrize('count', [0, 1, 11, 300])
def test_round_trip_keeps_every_field(count):
    original = frame_of(count, seed=count)
    decoded = decode(encode(original), max_markers=1000)
    assert (decoded.frame, decoded.time_us) == (original.frame, original.time_us)
    np.testing.assert_array_equal(decoded.ids, original.ids)
    np.testing.assert_array_equal(decoded.cond, original.cond)
    np.testing.assert_array_equal(decoded.xyz_mm, original.xyz_mm)
    assert decoded.xyz_mm.shape == (count, 3)


def test_nan_and_extreme_values_survive_bit_for_bit():
    frame = MarkerFrame.build(2**64 - 1, -2**63, [0, 2**32 - 1], [np.nan, -np.inf],
                              [[np.nan, np.inf, -0.0], [3.4e38, -3.4e38, 1e-45]])
    data = encode(frame)
    assert encode(decode(data)) == data


def test_encoder_refuses_what_the_format_cannot_carry():
    with pytest.raises(ValueError, match='do not fit'):
        encode(frame_of(MAX_MARKERS_PER_DATAGRAM + 1))
    with pytest.raises(ValueError, match='uint64'):
        encode(MarkerFrame.build(-1, 0, [], [], np.zeros((0, 3))))
    assert len(encode(frame_of(MAX_MARKERS_PER_DATAGRAM))) <= 65507


def test_each_kind_of_malformed_datagram_has_its_own_error():
    good = encode(frame_of(3))
    cases = [
        (good[:23], TruncatedDatagramError),
        (b'', TruncatedDatagramError),
        (b'SPMX' + good[4:], BadMagicError),
        (good[:4] + struct.pack('<H', 2) + good[6:], BadVersionError),
        (good[:-1], SizeMismatchError),
        (good + b'\0', SizeMismatchError),
        (good[:6] + struct.pack('<H', 4) + good[8:], SizeMismatchError),
        (good[:6] + struct.pack('<H', 65535) + good[8:], TooManyMarkersError),
    ]
    for data, error in cases:
        with pytest.raises(error) as raised:
            decode(data, max_markers=512)
        assert isinstance(raised.value, DatagramError)
        assert raised.value.reason != 'malformed'


def test_the_marker_limit_is_configurable():
    data = encode(frame_of(10))
    assert decode(data, max_markers=10).count == 10
    with pytest.raises(TooManyMarkersError, match='more than the maximum 9'):
        decode(data, max_markers=9)


# --- fuzz ------------------------------------------------------------------------------

MAX_MARKERS = 64


def oracle(data: bytes) -> str | None:
    """Return why a datagram is bad, worked out without the decoder; None if it is good."""
    if len(data) < 24:
        return 'truncated'
    if data[:4] != b'SPMK':
        return 'bad_magic'
    version, count = struct.unpack_from('<HH', data, 4)
    if version != 1:
        return 'bad_version'
    if count > MAX_MARKERS:
        return 'too_many_markers'
    if len(data) != 24 + 20 * count:
        return 'size_mismatch'
    return None


@st.composite
def valid_datagrams(draw):
    count = draw(st.integers(0, 12))
    header = b'SPMK' + struct.pack('<HHQq', 1, count, draw(st.integers(0, 2**64 - 1)),
                                   draw(st.integers(-2**63, 2**63 - 1)))
    return header + draw(st.binary(min_size=20 * count, max_size=20 * count))


@st.composite
def mutated_datagrams(draw):
    data = bytearray(draw(valid_datagrams()))
    kind = draw(st.sampled_from(['flip', 'truncate', 'extend', 'count', 'version', 'magic']))
    if kind == 'flip':
        for _ in range(draw(st.integers(1, 4))):
            position = draw(st.integers(0, len(data) - 1))
            data[position] ^= draw(st.integers(1, 255))
    elif kind == 'truncate':
        del data[draw(st.integers(0, len(data) - 1)):]
    elif kind == 'extend':
        data += draw(st.binary(min_size=1, max_size=45))
    elif kind == 'count':
        data[6:8] = struct.pack('<H', draw(st.integers(0, 65535)))
    elif kind == 'version':
        data[4:6] = struct.pack('<H', draw(st.integers(0, 65535)))
    else:
        data[0:4] = draw(st.binary(min_size=4, max_size=4))
    return bytes(data)


datagrams = st.one_of(st.binary(max_size=120), valid_datagrams(), mutated_datagrams())
BATCH = 10
# 1 000 examples of 10 datagrams each: 10 000 datagrams, fixed seed, no example database
FUZZ = settings(max_examples=1_000, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@FUZZ
@given(st.lists(datagrams, min_size=BATCH, max_size=BATCH))
def test_fuzz_the_parser_never_crashes_and_counts_every_bad_datagram(batch):
    expected = Counter(reason for reason in map(oracle, batch) if reason)
    counted = Counter()
    for data in batch:
        try:
            frame = decode(data, max_markers=MAX_MARKERS)
        except DatagramError as error:
            assert error.reason == oracle(data), (data, error)
            counted[error.reason] += 1
        else:
            assert oracle(data) is None, data
            assert encode(frame) == data  # a good datagram decodes to exactly what it says
    assert counted == expected
