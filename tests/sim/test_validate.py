"""validate.py --path: every path file format, from our planners, OMPL as most users set it up,
and hand-made defects; the verdict and the named first collision against the rational reference."""
import json

import numpy as np
import pytest

import maps
from cli import ROOT, assert_bad_input, run, run_here
from planners import registry
from planners.problem import Problem
from reference import _sat_hit, reference_entry, reference_free
from sim.options import ValidateOptions
from sim.validate import validate

VALIDATE = ROOT / "scripts" / "validate.py"


def reference_first_collision(world_map, path):
    """(segment, block, entry t) of the first colliding segment by the rational reference, or None."""
    blocks = np.asarray(world_map.blocks)
    for i in range(len(path) - 1):
        entries = [(reference_entry(path[i], path[i + 1], b), k) for k, b in enumerate(blocks)
                   if _sat_hit(path[i], path[i + 1], b)]
        if entries:
            t, k = min(entries)
            return i, k, float(t)
    return None


def save(path, points, kind):
    """Write points in one of the formats; returns the file."""
    if kind == "npy":
        f = path.with_suffix(".npy")
        np.save(f, points)
    elif kind == "txt":
        f = path.with_suffix(".txt")
        np.savetxt(f, points, fmt="%.17g")
    elif kind == "csv":
        f = path.with_suffix(".csv")
        f.write_text("x,y,z\n" + "\n".join(",".join(repr(float(v)) for v in p) for p in points) + "\n")
    elif kind == "csv-noheader":
        f = path.with_name(path.name + "-nh.csv")
        np.savetxt(f, points, fmt="%.17g", delimiter=",")
    elif kind == "json":
        f = path.with_suffix(".json")
        f.write_text(json.dumps(np.asarray(points).tolist()))
    else:  # an object with "path", as our report.json
        f = path.with_name(path.name + "-report.json")
        f.write_text(json.dumps({"map": "x", "path": np.asarray(points).tolist()}))
    return f


FORMATS = ["npy", "txt", "csv", "csv-noheader", "json", "report"]


def judge(tmp_path, world, points, kind="npy", **kw):
    f = save(tmp_path / f"p{len(list(tmp_path.iterdir()))}", points, kind)
    opts = ValidateOptions(map=world, path=str(f), render=False, execute=False, out=str(tmp_path / f"o-{f.name}"), **kw)
    return validate(opts)


def check_against_reference(report, code, world_map, points, clearance=0.0):
    everywhere = np.array([-1e300, -1e300, -1e300, 1e300, 1e300, 1e300])   # the boxes alone
    free = reference_free(everywhere, world_map.blocks, points[:-1], points[1:], grow=clearance)
    first = reference_first_collision(world_map, points) if clearance == 0 else None
    assert [s["free_exact"] for s in report["segments"]] == free.tolist()
    if first is None and clearance == 0:
        assert report["first_collision"] is None
    elif first is not None:
        seg, block, t = first
        assert report["first_collision"] == seg
        s = report["segments"][seg]
        assert s["block"] == block and s["map_line"] == int(world_map.lines[block])
        assert s["entry_t"] == pytest.approx(t, abs=1e-12)
        np.testing.assert_allclose(s["entry_point"], points[seg] + t * (points[seg + 1] - points[seg]), atol=1e-12)
        assert code == 1 and not report["valid"]
        assert report["verdict"].startswith(f"INVALID: segment {seg} of {len(points) - 1} enters block {block}")


@pytest.mark.parametrize("planner", ["astar", "birrt"])
def test_our_planners_paths_are_valid_in_every_format(tmp_path, planner):
    m = maps.load_map("room")
    s, g = maps.scenario("room")
    result = registry.make_planner(planner).solve(Problem(m, s, g), rng=np.random.default_rng(0))
    for kind in FORMATS:
        report, code = judge(tmp_path, "room", result.path, kind)
        assert code == 0 and report["valid"], (kind, report["reasons"])
        assert report["colliding_segments"] == 0 and report["ray_hits"] == 0
        assert min(seg["clearance_m"] for seg in report["segments"]) >= 0.01 - 1e-9


@pytest.mark.slow
def test_ompl_with_only_a_state_validity_checker_is_caught(tmp_path):
    pytest.importorskip("ompl")
    from ompl_naive import naive_rrtconnect_path

    invalid = 0
    for k, name in enumerate(maps.names()):
        m = maps.load_map(name)
        s, g = maps.scenario(name)
        points = naive_rrtconnect_path(m, s, g)
        if points is None:
            continue
        ref_free = reference_free(m.boundary, m.blocks, points[:-1], points[1:])
        for kind in FORMATS:
            report, code = judge(tmp_path, name, points, kind)
            check_against_reference(report, code, m, points)
            assert report["valid"] == bool(ref_free.all())
        invalid += not report["valid"]
        print(name, "valid" if report["valid"] else report["verdict"])
    # measured: most of its paths touch or cross a box (49 of 70 over seeds 0-9)
    assert invalid >= 1


def test_a_straight_line_through_a_wall(tmp_path):
    m = maps.load_map("room")
    s, g = maps.scenario("room")
    points = np.array([s, g])
    for kind in FORMATS:
        report, code = judge(tmp_path, "room", points, kind)
        check_against_reference(report, code, m, points)
        assert report["segments"][0]["depth_m"] > 0 and not report["segments"][0]["free_pybullet"]


def test_grazing_a_face_exactly_is_a_collision_and_a_hair_above_is_not(tmp_path):
    m = maps.load_map("single_cube")        # block 4.5 4.5 2.5 5.5 5.5 3.5
    s, g = np.array([4.0, 5.0, 3.5]), np.array([6.0, 5.0, 3.5])
    for kind in FORMATS:
        report, code = judge(tmp_path, "single_cube", np.array([s, g]), kind, start=s, goal=g)
        assert code == 1 and report["first_collision"] == 0
        seg = report["segments"][0]
        assert seg["block"] == 0 and seg["entry_t"] == 0.25 and seg["entry_point"] == [4.5, 5.0, 3.5]
        assert seg["depth_m"] == 0.0 and seg["clearance_m"] == 0.0 and not seg["free_pybullet"]
        check_against_reference(report, code, m, np.array([s, g]))
    lift = np.nextafter(3.5, 4.0)
    s2, g2 = s.copy(), g.copy()
    s2[2] = g2[2] = lift
    report, code = judge(tmp_path, "single_cube", np.array([s2, g2]), start=s2, goal=g2)
    assert code == 0 and report["segments"][0]["free_exact"]
    assert report["warnings"], "PyBullet's margin blocks it: said as a warning, not a verdict"


def test_leaving_the_boundary_by_1e_9(tmp_path):
    m = maps.load_map("single_cube")
    s, g = maps.scenario("single_cube")
    top = m.boundary[5]
    points = np.array([s, [s[0], s[1], top + 1e-9], [g[0], g[1], top], g])
    for kind in FORMATS:
        report, code = judge(tmp_path, "single_cube", points, kind)
        assert code == 1 and report["outside_boundary"] == [1] and report["first_collision"] is None
        assert "vertex 1 is outside the boundary by 1e-09 m" in report["verdict"]
    points[1, 2] = top
    assert judge(tmp_path, "single_cube", points, "txt")[1] == 0


def test_ending_short_of_the_goal(tmp_path):
    m = maps.load_map("single_cube")
    s, g = maps.scenario("single_cube")
    top = m.boundary[5] - 0.5
    points = np.array([s, [s[0], s[1], top], [g[0], g[1], top], g - [0.2, 0, 0]])
    for kind in FORMATS:
        report, code = judge(tmp_path, "single_cube", points, kind)
        assert code == 1 and report["goal_error_m"] == pytest.approx(0.2)
        assert "0.2 m from the goal" in report["verdict"] and "--goal-tolerance 0.3162" in report["verdict"]
    report, code = judge(tmp_path, "single_cube", points, "csv", goal_tolerance_m=0.3162)
    assert code == 0


def test_clearance_inflates_the_boxes(tmp_path):
    s, g = np.array([4.0, 5.0, 3.505]), np.array([6.0, 5.0, 3.505])
    assert judge(tmp_path, "single_cube", np.array([s, g]), start=s, goal=g)[1] == 0
    report, code = judge(tmp_path, "single_cube", np.array([s, g]), start=s, goal=g, clearance=0.01)
    assert code == 1 and "clearance zone only" in report["verdict"]
    seg = report["segments"][0]
    assert seg["depth_m"] == pytest.approx(0.005) and seg["penetration_m"] == 0.0


@pytest.mark.slow
def test_cli_valid_executes_and_renders_invalid_draws_red(tmp_path):
    m = maps.load_map("room")
    s, g = maps.scenario("room")
    good = registry.make_planner("astar").solve(Problem(m, s, g)).path
    f = save(tmp_path / "good", good, "csv")
    r = run(VALIDATE, "--map", "room", "--path", f, "--out", tmp_path / "good-out", "--video", "gif")
    assert r.returncode == 0, r.stderr
    assert "VALID:" in r.stdout
    report = json.loads((tmp_path / "good-out" / "report.json").read_text())
    e = report["execution"]
    assert e["collisions"] == 0 and e["mode"] == "blend" and e["first_contact_s"] is None
    for name in ("trajectory.csv", "plot.png", "viewer.html", "rollout.gif", "frames/0000.png"):
        assert (tmp_path / "good-out" / name).exists(), name
    bad = save(tmp_path / "bad", np.array([s, g]), "npy")
    r = run(VALIDATE, "--map", "room", "--path", bad, "--out", tmp_path / "bad-out", "--video", "gif")
    assert r.returncode == 1
    assert "INVALID: segment 0 of 1 enters block 3 (map line 18)" in r.stdout
    out = tmp_path / "bad-out"
    report = json.loads((out / "report.json").read_text())
    assert report["execution"] is None and not (out / "trajectory.csv").exists()
    html = (out / "viewer.html").read_text()
    assert "colliding segments" in html and "enters a box" in html
    from PIL import Image

    img = np.asarray(Image.open(out / "plot.png").convert("RGB")).astype(int)
    assert ((img[..., 0] > 200) & (img[..., 1] < 60) & (img[..., 2] < 60)).sum() > 200   # red segment drawn
    frame = np.asarray(Image.open(out / "frames" / "0039.png").convert("RGB")).astype(int)
    assert ((frame[..., 0] > 220) & (frame[..., 1] < 40) & (frame[..., 2] < 40)).sum() > 30
    r = run(VALIDATE, "--map", "room", "--path", bad, "--out", tmp_path / "anyway", "--no-render", "--execute-anyway")
    assert r.returncode == 1
    e = json.loads((tmp_path / "anyway" / "report.json").read_text())["execution"]
    assert e["collisions"] > 0 and 0 < e["first_contact_s"] < e["duration_s"]


@pytest.mark.parametrize("args, needle", [
    (["--map", "room", "--path", "{nan}"], "not a finite number"),
    (["--map", "room", "--path", "{missing}"], "no such file"),
    (["--map", "room", "--path", "{huge}"], "100001 points is more than the 100000 a path may have"),
    (["--map", "nowhere", "--path", "{nan}"], "nowhere"),
    (["--map", "room"], "give either"),
    (["--path", "{nan}"], "--path needs --map"),
    (["--map", "room", "--path", "{good}", "--clearance", "-1"], "--clearance must be"),
    (["--map", "room", "--path", "{good}", "--goal-tolerance", "nan"], "not a finite number"),
    (["--map", "room", "--path", "{good}", "--report", "{good}"], "would replace the path file"),
    (["--suite", "bundled"], "--suite needs --planner"),
    (["--suite", "bundled", "--planner", "nofile.py:X"], "nofile.py: no such file"),
    (["--suite", "nosuite.json", "--planner", "{plugin}:StraightLine"], "no such suite file"),
    (["--suite", "bundled", "--planner", "{plugin}:StraightLine", "--scheduler", "tcp://127.0.0.1:1"], "cannot connect"),
    (["--suite", "bundled", "--planner", "{plugin}:StraightLine", "--scheduler", "nonsense"], "expected tcp://HOST:PORT"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, args, needle):
    (tmp_path / "nan.txt").write_text("1 5 1.5\n1 nan 2\n")
    np.save(tmp_path / "good.npy", np.array([[1.0, 5.0, 1.5], [1.0, 5.0, 1.6]]))
    np.save(tmp_path / "huge.npy", np.tile([1.0, 5.0, 1.5], (100_001, 1)))
    names = {"nan": tmp_path / "nan.txt", "missing": tmp_path / "none.csv", "good": tmp_path / "good.npy",
             "huge": tmp_path / "huge.npy", "plugin": ROOT / "tests" / "plugins" / "straight.py"}
    r = run_here(VALIDATE, *[a.format(**names) for a in args], "--out", tmp_path / "o", cwd=tmp_path)
    assert_bad_input(r, needle)
    assert not (tmp_path / "o" / "report.json").exists()


def test_a_map_without_boxes_writes_standard_json(tmp_path):
    (tmp_path / "empty.txt").write_text("boundary 0 0 0 10 10 10\n")
    np.savetxt(tmp_path / "p.txt", [[1, 1, 1], [9, 9, 9]])
    r = run(VALIDATE, "--map", tmp_path / "empty.txt", "--path", tmp_path / "p.txt", "--out", tmp_path / "o",
            "--no-render")
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "o" / "report.json").read_text()
    assert "Infinity" not in text and "NaN" not in text
    report = json.loads(text)
    assert report["segments"][0]["clearance_m"] is None and report["execution"]["min_clearance"] is None


def test_a_single_point_path(tmp_path):
    s = np.array([1.0, 5.0, 1.5])
    report, code = judge(tmp_path, "room", s[None], start=s, goal=s)
    assert code == 0 and len(report["segments"]) == 1 and report["length"] == 0.0


@pytest.mark.slow
def test_a_densely_sampled_path_is_executed_on_its_chords(tmp_path):
    """20,000 points 1 mm apart in a zigzag: validated, executed and rendered in seconds, the
    wiggle passed on the one free chord it stays within 1 mm of (it stopped at each of its
    19,998 corners while the blend had a cap, and searching them all would take hours)."""
    pts = np.array([1.0, 5.0, 1.5]) + np.linspace(0, 1, 20000)[:, None] * np.array([0.5, 0.5, 0.0])
    pts[1:-1:2, 2] += 1e-3
    f = save(tmp_path / "zigzag", pts, "txt")
    r = run(VALIDATE, "--map", "room", "--path", str(f), "--start", "1", "5", "1.5", "--goal", "1.5", "5.5", "1.5",
            "--out", str(tmp_path / "o"), timeout=300)
    assert r.returncode == 0, r.stderr
    e = json.loads((tmp_path / "o" / "report.json").read_text())["execution"]
    assert e["blend_corners_searched"] == 0 and e["blended_corners"] == 19998 and e["collisions"] == 0
    assert e["duration_s"] < 0.1 * e["rest_to_rest_duration_s"] and e["max_corridor_violation"] == 0
    assert "19998 vertices passed without stopping, searched as the 0 corners of its chords" in r.stdout
    assert e["max_deviation"] <= 1e-3 * (1 + 1e-6)      # the chord is within 1 mm of every vertex


def test_shorten_writes_a_taut_path_that_validates_and_names_how_much_shorter(tmp_path):
    """A* by the lattice metric without smoothing gives a lattice path; --shorten writes it taut in
    its own corridor: full-precision CSV that validates again, at most as long, and the report and
    summary say how much."""
    m, (s, g) = maps.load_map("window"), maps.scenario("window")
    raw = registry.make_planner("astar_raw", any_angle=False).solve(Problem(m, s, g))
    src = save(tmp_path / "raw", raw.path, "csv")
    out_csv = tmp_path / "short.csv"
    r = run_here(VALIDATE, "--map", "window", "--path", src, "--shorten", out_csv, "--clearance", "0.01",
                 "--no-execute", "--no-render", "--out", tmp_path / "o")
    assert r.returncode == 0, r.stderr
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    sh = report["shortened"]
    short = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    assert np.array_equal(short, np.array(sh["path"]))   # written in full precision
    assert np.array_equal(short[0], raw.path[0]) and np.array_equal(short[-1], raw.path[-1])
    assert sh["length_before_m"] == pytest.approx(raw.length) and sh["length_m"] < 0.95 * raw.length
    assert sh["residual"] < 1e-3 and sh["bends_on_edges"] == len(short) - 2
    assert np.all(reference_free(m.boundary, m.blocks, short[:-1], short[1:], grow=0.01))
    assert f"{100 * sh['shorter_by']:.1f} % shorter" in r.stdout and str(out_csv) in r.stdout
    again = run_here(VALIDATE, "--map", "window", "--path", out_csv, "--clearance", "0.01", "--no-execute",
                     "--no-render", "--out", tmp_path / "o2")
    assert again.returncode == 0 and "VALID" in again.stdout


def test_an_invalid_path_is_not_shortened(tmp_path):
    m, (s, g) = maps.load_map("single_cube"), maps.scenario("single_cube")
    src = save(tmp_path / "through", np.array([s, g]), "csv")   # straight through the cube
    out_csv = tmp_path / "short.csv"
    r = run_here(VALIDATE, "--map", "single_cube", "--path", src, "--shorten", out_csv, "--no-execute",
                 "--no-render", "--out", tmp_path / "o")
    assert r.returncode == 1
    assert "not shortened: the path is invalid (first collision: segment 0)" in r.stdout
    assert not out_csv.exists()
    assert json.loads((tmp_path / "o" / "report.json").read_text())["shortened"] is None


def test_shorten_refuses_to_overwrite_its_input(tmp_path):
    m, (s, g) = maps.load_map("single_cube"), maps.scenario("single_cube")
    src = save(tmp_path / "p", registry.make_planner("astar").solve(Problem(m, s, g)).path, "csv")
    before = src.read_bytes()
    r = run_here(VALIDATE, "--map", "single_cube", "--path", src, "--shorten", src, "--no-execute", "--no-render",
                 "--out", tmp_path / "o")
    assert r.returncode == 2 and "--shorten" in r.stderr.replace("(--shorten)", "--shorten")
    assert src.read_bytes() == before


def test_the_report_writer_is_json_dumps_indent_2_with_long_lists_one_item_a_line():
    """Small reports byte for byte as json.dumps(indent=2); a list of more than COMPACT_LIST
    items one compact item per line (a 100,000-point report written by the C encoder);
    infinities as null; the same values read back."""
    from sim.outputs import COMPACT_LIST, json_safe, report_json

    small = {"a": 1, "b": [1.5, {"c": [], "d": {}}], "e": {"f": None, "g": "x"}, "h": []}
    assert report_json(small) == json.dumps(small, indent=2)
    long = {"path": [[float(i), 0.5, 1.0] for i in range(COMPACT_LIST + 1)],
            "segments": [{"index": i, "clearance_m": float("inf") if i == 3 else 0.25} for i in range(COMPACT_LIST + 1)]}
    text = report_json(long)
    assert json.loads(text) == json_safe(long) and "Infinity" not in text
    lines = text.splitlines()
    assert '    [0.0, 0.5, 1.0],' in lines and '    {"index": 3, "clearance_m": null},' in lines
    assert len(lines) == 2 * (COMPACT_LIST + 1) + 6


def test_the_reports_long_lists_as_arrays_write_as_the_lists_they_stand_for(tmp_path):
    """PointRows and SegmentRecords (a long report's arrays) behave as their lists and are
    written byte for byte as those lists would be, to a string or streamed to a file (also
    when a non-finite number elsewhere sends the writer back to the start)."""
    from sim.outputs import COMPACT_LIST, report_json, write_report_json
    from sim.rows import PointRows, SegmentRecords

    rng = np.random.default_rng(4)
    for n in (3, COMPACT_LIST + 5):
        pts = rng.uniform(-5, 5, (n + 1, 3))
        clear = rng.uniform(0, 1, n)
        clear[1] = np.inf
        free = clear > 0.2
        extra = {i: {"block": i, "map_line": None, "entry_point": pts[i].tolist(), "entry_t": 0.5, "depth_m": 0.1,
                     "penetration_m": 0.0} for i in np.flatnonzero(~free).tolist()}
        records = SegmentRecords(np.arange(n), pts[:-1], pts[1:], free, np.ones(n, bool), clear, extra)
        plain = [{"index": i, "p0": pts[i].tolist(), "p1": pts[i + 1].tolist(), "free_exact": bool(free[i]),
                  "free_pybullet": True, "clearance_m": None if i == 1 else float(clear[i]), **extra.get(i, {})}
                 for i in range(n)]
        assert records == plain and records[-1] == plain[-1] and records[1:3] == plain[1:3]
        assert PointRows(pts) == pts.tolist() and PointRows(pts)[-2] == pts[-2].tolist()
        for bad in (1.0, float("inf")):
            viewed = {"path": PointRows(pts), "segments": records, "x": bad}
            listed = {"path": pts.tolist(), "segments": plain, "x": bad}
            assert report_json(viewed) == report_json(listed)
            with open(tmp_path / "r.json", "w") as fh:
                write_report_json(viewed, fh)
            assert (tmp_path / "r.json").read_text() == report_json(listed)
    with pytest.raises(IndexError):
        PointRows(pts)[len(pts)]
