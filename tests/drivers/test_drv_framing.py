"""Line framing: CRC-8, frame round trips, and a parser that never crashes on garbage."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from whirlrig.drivers.framing import MAX_FRAME, SEQ_MODULUS, Frame, FrameParser, crc8, encode_frame, format_number


def test_crc8_smbus_check_value():
    # CRC-8/SMBUS catalogue check value
    assert crc8(b"123456789") == 0xF4
    assert crc8(b"") == 0


def test_documented_example_frame():
    assert encode_frame(3, ["DUTY", "45.000"]) == b"$3,DUTY,45.000*96\n"


def test_round_trip_and_counters():
    p = FrameParser()
    frames = [encode_frame(i, ["STAT", f"{i}.5", "1"]) for i in range(5)]
    out = p.feed(b"".join(frames))
    assert out == [Frame(i, ("STAT", f"{i}.5", "1")) for i in range(5)]
    assert p.ok == 5 and p.bad == 0


def test_bad_checksum_is_counted_and_skipped():
    p = FrameParser()
    good = encode_frame(1, ["HB"])
    bad = bytearray(encode_frame(2, ["DUTY", "10.00"]))
    bad[5] = ord("9")            # corrupt one character of the body
    out = p.feed(bytes(bad) + good)
    assert [f.seq for f in out] == [1]
    assert p.crc_errors == 1 and p.bad == 1


def test_truncated_frame_followed_by_a_new_one():
    p = FrameParser()
    out = p.feed(b"$7,DUTY,4" + encode_frame(8, ["HB"]))
    assert [f.seq for f in out] == [8]
    assert p.bad == 1


def test_partial_frames_across_chunks():
    data = encode_frame(9, ["P", "123456"]) + encode_frame(10, ["T", "999"])
    p = FrameParser()
    got = []
    for i in range(len(data)):
        got += p.feed(data[i:i + 1])
    assert [(f.seq, f.fields) for f in got] == [(9, ("P", "123456")), (10, ("T", "999"))]


def test_overlong_line_is_dropped():
    p = FrameParser()
    assert p.feed(b"$1," + b"A" * (2 * MAX_FRAME)) == []
    assert p.bad == 1
    assert p.feed(encode_frame(2, ["HB"]))[0].seq == 2


@pytest.mark.parametrize("fields", [["A*B"], ["a,b"], [""], ["x\n"]])
def test_encoder_rejects_forbidden_fields(fields):
    with pytest.raises(ValueError):
        encode_frame(1, fields)


def test_encoder_rejects_bad_seq_and_numbers():
    # issue 9: request numbers are 32 bit (a stale ACK can never match after an 8-bit wrap)
    assert FrameParser().feed(encode_frame(256, ["HB"]))[0].seq == 256
    assert FrameParser().feed(encode_frame(SEQ_MODULUS - 1, ["HB"]))[0].seq == SEQ_MODULUS - 1
    with pytest.raises(ValueError):
        encode_frame(SEQ_MODULUS, ["HB"])
    with pytest.raises(ValueError):
        encode_frame(-1, ["HB"])
    with pytest.raises(ValueError):
        format_number(float("nan"))
    assert format_number(-0.0001, 2) == "0.00"


_field = st.text(alphabet=st.characters(min_codepoint=0x20, max_codepoint=0x7E, blacklist_characters="$*,"),
                 min_size=1, max_size=8)


@settings(max_examples=300, deadline=None)
@given(noise=st.lists(st.binary(max_size=40), max_size=6),
       frames=st.lists(st.tuples(st.integers(0, 255), st.lists(_field, min_size=1, max_size=5)), max_size=6),
       cut=st.integers(1, 7))
def test_fuzz_good_frames_survive_garbage(noise, frames, cut):
    """Good frames between arbitrary garbage are all found (unless the garbage ends in an
    unterminated '$' that swallows the next frame, which the parser then counts as bad);
    the parser never raises, whatever the chunking."""
    encoded = [encode_frame(s, f) for s, f in frames]
    stream = b""
    for i, fr in enumerate(encoded):
        junk = noise[i] if i < len(noise) else b""
        stream += junk.replace(b"$", b"#") + b"\n" + fr
    p = FrameParser()
    got = []
    for i in range(0, len(stream), cut):
        got += p.feed(stream[i:i + cut])
    assert [(g.seq, list(g.fields)) for g in got] == [(s, list(f)) for s, f in frames]


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=400))
def test_fuzz_parser_never_raises(data):
    p = FrameParser()
    out = p.feed(data)
    for f in out:
        assert 0 <= f.seq < SEQ_MODULUS and all(f.fields)
    assert p.ok == len(out)
