"""maps.pathfile: every format reads the same points; every defect is a named error."""
import json
from pathlib import Path

import numpy as np
import pytest

from maps.pathfile import PathFileError, load_path

DATA = Path(__file__).resolve().parents[1] / "data"

PTS = np.array([[1.0, 5.0, 1.5], [0.1 + 0.2, 7.25, 1.5], [9.0, 7.0, 1.5]])


def _write_all(tmp_path):
    files = {}
    np.save(tmp_path / "p.npy", PTS)
    files["npy"] = tmp_path / "p.npy"
    np.savetxt(tmp_path / "p.txt", PTS)
    files["txt"] = tmp_path / "p.txt"
    np.savetxt(tmp_path / "p.csv", PTS, delimiter=",", fmt="%.17g")
    files["csv"] = tmp_path / "p.csv"
    (tmp_path / "h.csv").write_text("x,y,z\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in PTS) + "\n")
    files["csv header"] = tmp_path / "h.csv"
    (tmp_path / "t.csv").write_text("t,x,y,z\n" + "\n".join(f"{k}," + ",".join(repr(float(v)) for v in r) for k, r in enumerate(PTS)))
    files["trajectory.csv"] = tmp_path / "t.csv"
    (tmp_path / "l.json").write_text(json.dumps(PTS.tolist()))
    files["json list"] = tmp_path / "l.json"
    (tmp_path / "r.json").write_text(json.dumps({"map": "room", "path": PTS.tolist(), "status": "solved"}))
    files["report.json"] = tmp_path / "r.json"
    return files


def test_every_format_reads_the_same_doubles(tmp_path):
    for kind, f in _write_all(tmp_path).items():
        got = load_path(f)
        assert got.dtype == np.float64 and np.array_equal(got, PTS), kind


BAD_FILES = [(name, content.encode("latin-1") if binary else content, needle)
             for name, content, binary, needle in json.loads((DATA / "bad_path_files.json").read_text())]


@pytest.mark.parametrize("name, content, needle", BAD_FILES)
def test_bad_files_are_named_errors(tmp_path, name, content, needle):
    f = tmp_path / name
    f.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(PathFileError, match=None) as err:
        load_path(f)
    assert needle in str(err.value) and name in str(err.value)


def test_bad_npy_and_missing_files(tmp_path):
    np.save(tmp_path / "a.npy", np.zeros((3, 2)))
    np.save(tmp_path / "o.npy", np.array(["a", "b"]))
    np.save(tmp_path / "n.npy", np.array([[0, 0, np.inf]]))
    (tmp_path / "t.npy").write_bytes(b"\x93NUMPY trunc")
    for f, needle in [("a.npy", "shape (3, 2)"), ("o.npy", "dtype"), ("n.npy", "not finite"), ("t.npy", "not a readable"),
                      ("missing.txt", "no such file"), (".", "not a regular file")]:
        with pytest.raises(PathFileError) as err:
            load_path(tmp_path / f)
        assert needle in str(err.value)


def test_a_single_point_is_a_path(tmp_path):
    (tmp_path / "one.txt").write_text("1 2 3\n")
    assert load_path(tmp_path / "one.txt").shape == (1, 3)


def test_the_fast_reader_agrees_with_the_line_parser(tmp_path, monkeypatch):
    """numpy's reader (the common file) and the line-by-line parser give the same doubles, or
    the fast one steps aside and the line parser names the error, on generated files of every
    text shape: headers picking columns, comments, blank lines, odd spacing, awkward numbers."""
    import maps.pathfile as pf

    rng = np.random.default_rng(2)
    pts = rng.uniform(-1e3, 1e3, (500, 3)) * 10.0 ** rng.integers(-6, 6, (500, 1))
    body = [",".join(repr(float(v)) for v in p) for p in pts]
    texts = {
        "plain.csv": "\n".join(body) + "\n",
        "header.csv": "x,y,z\n" + "\n".join(body),
        "traj.csv": "t,x,y,z\n" + "\n".join(f"{i * 0.01!r},{b}" for i, b in enumerate(body)),
        "comments.csv": "# a path\n\n" + "\n".join(b + ("  # note" if i % 7 == 0 else "") for i, b in enumerate(body)),
        "spaced.csv": "\n".join(" , ".join(b.split(",")) for b in body),
        "white.txt": "\n".join("  ".join(b.split(",")) for b in body),
        "awkward.txt": "1e5 .5 -0.\n+1 1. 1E-3\n",
        "ragged.csv": "\n".join(body[:5]) + "\n1,2\n",
        "nan.txt": "1 2 3\n1 nan 3\n",
        "word.csv": "x,y,z\n1,2,3\n1,two,3\n",
        "underscore.txt": "1_0 2 3\n",
        "two_headers.csv": "x,y,z\nx,y,z\n1,2,3\n",
        "too_many.txt": "0 0 0\n" * (pf.MAX_PATH_POINTS + 1),
        "crlf.csv": "x,y,z\r\n" + "\r\n".join(body),
        "cr.csv": "x,y,z\r" + "\r".join(body),
        "formfeed.txt": "1 2 3\x0c4 5 6\n",
    }
    for name, text in texts.items():
        f = tmp_path / name
        f.write_text(text)
        try:
            fast = load_path(f)
        except PathFileError as exc:
            fast = str(exc)
        monkeypatch.setattr(pf, "_fast_rows", lambda text, sep: None)
        try:
            slow = load_path(f)
        except PathFileError as exc:
            slow = str(exc)
        monkeypatch.undo()
        if isinstance(slow, str):
            assert fast == slow, name
        else:
            assert isinstance(fast, np.ndarray) and np.array_equal(fast, slow), name
    for name in ("plain.csv", "header.csv", "traj.csv", "comments.csv", "white.txt", "awkward.txt", "crlf.csv"):   # read fast
        assert pf._fast_rows(texts[name], None if name.endswith(".txt") else ",") is not None, name


def test_a_json_path_too_long_is_refused_before_or_while_parsing(tmp_path, monkeypatch):
    """A list of more triples than a path may have is refused from its brackets, before any
    number is parsed; an object (a report.json) as soon as it holds more numbers than such a
    path's report could; a path at the limit still reads."""
    import maps.pathfile as pf

    monkeypatch.setattr(pf, "MAX_PATH_POINTS", 10)
    calls, real = [], pf.parse_json

    def counted(*args, **kwargs):
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(pf, "parse_json", counted)
    f = tmp_path / "long.json"
    f.write_text(json.dumps([[0.0, 0.0, float(i)] for i in range(11)]))
    with pytest.raises(PathFileError, match="11 points is more than the 10"):
        load_path(f)
    assert not calls                                      # refused before parsing
    f.write_text(json.dumps({"path": [[0.0, 0.0, float(i)] for i in range(pf.JSON_NUMBERS_PER_POINT * 10)]}))
    with pytest.raises(PathFileError, match="more than 200 numbers"):
        load_path(f)
    f.write_text(json.dumps([[0.0, 0.0, float(i)] for i in range(10)]))
    assert load_path(f).shape == (10, 3)
