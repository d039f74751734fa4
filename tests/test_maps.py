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
    seed = Path(__file__).resolve().parents[1].parent / "shared" / "seed-maps" / "room.txt"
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
