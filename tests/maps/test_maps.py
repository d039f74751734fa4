import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import maps
from maps import MapError, parse_map
from maps.format import read_map_file


def test_bundled_maps_and_scenarios():
    assert maps.names() == ["single_cube", "maze", "flappy_bird", "monza", "window", "tower", "room"]
    for name in maps.names():
        m = maps.load_map(name)
        assert m.boundary.shape == (6,) and m.blocks.shape[1] == 6 and len(m.blocks) > 0
        start, goal = maps.scenario(name)
        assert start.shape == goal.shape == (3,)
    assert len(maps.load_map("room").blocks) == 24
    assert len(maps.load_map("tower").blocks) == 21  # tab-separated lines and commented-out blocks
    assert np.allclose(maps.scenario("window")[0], [0.2, -4.9, 0.2])


def test_bundled_map_matches_shared_seed(tmp_path):
    from pathlib import Path
    seed = Path(__file__).resolve().parents[2].parent / "shared" / "seed-maps" / "room.txt"
    if not seed.exists():
        pytest.skip("shared/ not beside the checkout")
    assert np.array_equal(read_map_file(seed).blocks, maps.load_map("room").blocks)


def test_colour_optional_and_comments():
    m = parse_map("# hi\n\nboundary 0 0 0 1 1 1   # trailing\nblock 0 0 0 .5 .5 .5\nblock 0 0 0 1 1 1 255 0 0\n")
    assert len(m.blocks) == 2
    assert m.colors.tolist() == [[120, 120, 120], [255, 0, 0]]
    assert parse_map("boundary 0 0 0 1 1 1").blocks.shape == (0, 6)


def test_block_may_stick_out_and_be_flat():
    m = parse_map("boundary 0 0 0 1 1 1\nblock -1 -1 0.5 2 2 0.5")
    assert m.blocks[0, 2] == m.blocks[0, 5]


@pytest.mark.parametrize("text,line,reason", [
    ("", None, "empty file"),
    ("# only a comment\n", None, "no boundary"),
    ("block 0 0 0 1 1 1", None, "no boundary"),
    ("boundary 0 0 0 1 1 1\nboundary 0 0 0 2 2 2", 2, "second boundary"),
    ("boundary 0 0 0 1 1 1\nwall 0 0 0 1 1 1", 2, "unknown keyword"),
    ("boundary 0 0 0 1 1", 1, "6 coordinates"),
    ("boundary 0 0 0 1 1 1 1 1", 1, "6 coordinates"),
    ("boundary 0 0 0 1 1 1\nblock 0 0 0 1 1 x", 2, "not a number"),
    ("boundary 0 0 0 1 1 nan", 1, "finite"),
    ("boundary 0 0 0 1 1 1\nblock 0 0 0 inf 1 1", 2, "finite"),
    ("boundary 0 0 0 1 1 1\n\nblock 0 2 0 1 1 1", 3, "ymin 2 > ymax 1"),
    ("boundary 1 0 0 0 1 1", 1, "xmin 1 > xmax 0"),
])
def test_parse_errors_name_file_line_and_reason(text, line, reason):
    with pytest.raises(MapError) as info:
        parse_map(text, source="bad.txt")
    msg = str(info.value)
    assert msg.startswith(f"bad.txt:{line}:" if line else "bad.txt:")
    assert reason in msg


def test_file_errors(tmp_path):
    with pytest.raises(MapError, match="no such file"):
        maps.load_map(tmp_path / "missing.txt")
    with pytest.raises(MapError, match="neither a bundled map"):
        maps.load_map("no_such_map")
    binary = tmp_path / "bin.txt"
    binary.write_bytes(b"boundary 0 0 0 1 1 1\n\xff\xfe")
    with pytest.raises(MapError, match=r"bin.txt:2: undecodable"):
        maps.load_map(binary)
    nul = tmp_path / "nul.txt"
    nul.write_bytes(b"boundary 0 0 0 1 1 1\x00\n")
    with pytest.raises(MapError, match="binary"):
        maps.load_map(nul)
    with pytest.raises(MapError, match="not a regular file"):
        maps.load_map(tmp_path)
    with pytest.raises(MapError, match="no bundled scenario"):
        maps.scenario("nope")


def test_map_arrays_are_read_only():
    m = maps.load_map("room")
    with pytest.raises(ValueError):
        m.blocks[0, 0] = 5


number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5)).map(str)
token = st.one_of(number, st.sampled_from(["boundary", "block", "#", "x", "1e400", "-", ""]),
                  st.text(max_size=4))
line = st.lists(token, max_size=11).map(" ".join)


@settings(max_examples=400, deadline=None)
@given(st.lists(line, max_size=8))
def test_parser_fuzz_returns_map_or_maperror(lines):
    text = "\n".join(lines)
    try:
        m = parse_map(text)
    except MapError:
        return
    assert m.boundary.shape == (6,)
    assert np.all(np.isfinite(m.boundary)) and np.all(m.boundary[:3] <= m.boundary[3:])
    assert m.blocks.ndim == 2 and m.blocks.shape[1] == 6
    assert np.all(m.blocks[:, :3] <= m.blocks[:, 3:])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-10, 10)] * 3, *[st.floats(0, 5)] * 3), max_size=6))
def test_parser_round_trip(boxes):
    text = "boundary -10 -10 -10 20 20 20\n" + "\n".join(
        "block " + " ".join(repr(v) for v in (x, y, z, x + dx, y + dy, z + dz)) for x, y, z, dx, dy, dz in boxes)
    m = parse_map(text)
    assert len(m.blocks) == len(boxes)
    want = [(x, y, z, x + dx, y + dy, z + dz) for x, y, z, dx, dy, dz in boxes]
    assert m.blocks.tolist() == [list(b) for b in want]
    assert m.boundary.tolist() == [-10, -10, -10, 20, 20, 20]
    again = parse_map(maps.format_map(m))
    assert np.array_equal(again.blocks, m.blocks) and np.array_equal(again.colors, m.colors)


def _same_outcome(text):
    """parse_map (fast path first) and parse_lines give the same map or the same error."""
    from maps.format import parse_lines

    try:
        slow = parse_lines(text)
    except MapError as exc:
        with pytest.raises(MapError) as info:
            parse_map(text)
        assert str(info.value) == str(exc)
        return
    fast = parse_map(text)
    for attr in ("boundary", "blocks", "colors"):
        assert np.array_equal(getattr(fast, attr), getattr(slow, attr)), attr


@settings(max_examples=400, deadline=None)
@given(st.lists(line, max_size=8))
def test_fast_parser_agrees_with_the_line_parser_on_fuzz(lines):
    _same_outcome("\n".join(lines))


decimal = st.one_of(st.floats(-1e6, 1e6, allow_nan=False).map(repr), st.integers(-999, 999).map(str),
                    st.sampled_from(["1.", ".5", "+3", "-0", "1e-3", "2E+2", "0.1000000000000000055511151231257827"]))
record = st.tuples(st.sampled_from(["block", "boundary"]), st.lists(decimal, min_size=6, max_size=6),
                   st.sampled_from([[], ["255", "0", "12.5"]]), st.sampled_from([" ", "\t", "  "]),
                   st.sampled_from(["", "  # note", "\r", "\t"]))


@settings(max_examples=300, deadline=None)
@given(st.lists(record, min_size=1, max_size=12), st.sampled_from(["\n", "\r\n"]))
def test_fast_parser_agrees_with_the_line_parser_on_well_formed_files(records, newline):
    lines = []
    for keyword, numbers, colour, gap, tail in records:
        lo = [float(v) for v in numbers[:3]]
        hi = [float(v) for v in numbers[3:]]
        nums = [repr(min(a, b)) for a, b in zip(lo, hi)] + [repr(max(a, b)) for a, b in zip(lo, hi)]
        lines.append(keyword + gap + gap.join(nums + colour) + tail)
    _same_outcome(newline.join(lines) + newline)


def test_fast_parser_is_used_and_exact_on_a_large_file(tmp_path):
    from maps.format import _parse_fast, parse_lines

    rng = np.random.default_rng(5)
    lo = rng.uniform(-50, 50, (20_000, 3))
    m = maps.Map(boundary=[-60, -60, -60, 60, 60, 60], blocks=np.hstack([lo, lo + rng.uniform(0, 1, lo.shape)]))
    text = maps.format_map(m)
    assert _parse_fast(text.encode()) is not None
    assert np.array_equal(parse_map(text).blocks, m.blocks)
    assert np.array_equal(parse_lines(text).blocks, m.blocks)


@pytest.mark.parametrize("number", ["-0", "+0.0", "00012", "1.", ".5", "1e-400", "1e400", "1.5e+3", "2E-2",
                                    "1234567890123456789012345", "0.1000000000000000055511151231257827",
                                    "9007199254740993", "1e22", "1e23", "123456789e-30", ".e5", "1e", "e5",
                                    "+-1", "1.2.3", "1e5e5", "--1", "0x10", "1_0", "nan", "inf"])
def test_the_compiled_scanner_reads_each_number_as_float_does(number):
    """Numbers at the fast path's edges (Clinger's: mantissa <= 2^53, |exponent| <= 22) and off it,
    and tokens that are not numbers: the same map or the same error as the line parser."""
    _same_outcome(f"boundary 0 0 0 1e30 1e30 1e30\nblock 0 0 0 1 1 1\nblock {number} 0 0 1e30 1 1\n")
    _same_outcome(f"boundary 0 0 0 1e30 1e30 1e30\nblock 0 0 0 {number} 1 1 1 2 3\n")


def test_the_fast_parser_reads_every_bundled_and_generated_map_as_the_line_parser():
    from maps.format import _parse_fast, format_map, parse_lines
    from maps.generate import HELD_OUT, random_forest, walled_world

    worlds = [maps.load_map(name) for name in maps.names()]
    worlds += [HELD_OUT[kind](np.random.default_rng(seed))[0] for kind in HELD_OUT for seed in range(3)]
    worlds += [random_forest(300, np.random.default_rng(1)), walled_world(np.random.default_rng(2))]
    for m in worlds:
        text = format_map(m)
        assert _parse_fast(text.encode()) is not None, m.name
        fast, slow = parse_map(text), parse_lines(text)
        for attr in ("boundary", "blocks", "colors", "lines"):
            assert np.array_equal(getattr(fast, attr), getattr(slow, attr)), (m.name, attr)
        assert np.array_equal(fast.blocks, m.blocks), m.name


def test_a_file_scanned_in_parts_reads_as_one(monkeypatch):
    """Parts cut at newlines (here a few lines each, four threads): the same map, line numbers,
    slow numbers and errors as the line parser, wherever the part boundaries fall."""
    from maps import format as fmt

    monkeypatch.setattr(fmt, "SCAN_PART_BYTES", 64)
    monkeypatch.setattr(fmt.os, "sched_getaffinity", lambda pid: set(range(4)), raising=False)
    rows = ["boundary -1 -1 -1 50 50 50  # the world"] + [f"block {k} 0 0 {k + 1} 1 1" for k in range(40)]
    rows[7] = "block 0.1000000000000000055511151231257827 0 0 1 1 1 10 20 30"   # off the fast path
    rows[23] = "  # a comment line"
    rows[31] = "block 1e-400 0 0 1 1 1"
    text = "\n".join(rows) + "\n"
    assert len(fmt._scan_parts(np.frombuffer(text.encode(), np.uint8))[0]) == 40   # records from every part
    _same_outcome(text)
    assert parse_map(text).lines.tolist() == [k + 1 for k in range(1, 41) if k != 23]
    for bad in (35, 38):
        broken = rows.copy()
        broken[bad] = "block 1 2 3"
        _same_outcome("\n".join(broken) + "\n")
        with pytest.raises(MapError, match=f":{bad + 1}:"):
            parse_map("\n".join(broken) + "\n")
