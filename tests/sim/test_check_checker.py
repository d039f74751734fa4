"""check_checker.py: the exact checker passes; each known defect is caught in its categories, and
every example it prints really is misjudged by the function."""
import importlib.util
import json

import numpy as np
import pytest

from cli import ROOT, assert_bad_input, run, run_here
from planners.foreign.audit import CATEGORIES, make_cases
from planners.geometry.exact import hits
from reference import _sat_hit

CHECK = ROOT / "scripts" / "check_checker.py"
CHECKERS = ROOT / "tests" / "plugins" / "checkers.py"


def _module():
    spec = importlib.util.spec_from_file_location("test_checkers", CHECKERS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def audit(tmp_path, func, *args, cases=1400):
    rep = tmp_path / f"{func}.json"
    r = run(CHECK, f"{CHECKERS}:{func}", "--cases", cases, "--report", rep, *args)
    return r, (json.loads(rep.read_text()) if rep.exists() else None)


def test_case_truths_are_exact():
    cases = make_cases(700, seed=5)
    for i in range(len(cases.p0)):
        box = cases.case_boxes(i)[0, :6]
        assert cases.truth[i] == _sat_hit(cases.p0[i], cases.p1[i], box), (cases.category[i], i)
    for cat in CATEGORIES:      # every category has both answers, or only the one it is about
        truths = {bool(t) for t, c in zip(cases.truth, cases.category) if c == cat}
        assert truths, cat
    touching = [c for c, t in zip(cases.category, cases.truth) if t]
    assert {"face_touch", "edge_touch", "corner_touch", "in_face_plane", "float32_box"} <= set(touching)


@pytest.mark.slow
def test_the_exact_checker_has_no_false_answers(tmp_path):
    r, rep = audit(tmp_path, "correct")
    assert r.returncode == 0, r.stdout + r.stderr
    assert rep["false_free"] == 0 and rep["false_blocked"] == 0 and rep["cases"] >= 1400
    r, rep = audit(tmp_path, "correct_free", "--returns", "free")
    assert r.returncode == 0 and rep["false_free"] == rep["false_blocked"] == 0
    r, rep = audit(tmp_path, "correct_many", "--signature", "segment-boxes", cases=700)
    assert r.returncode == 0 and rep["false_free"] == rep["false_blocked"] == 0


@pytest.mark.slow
def test_our_guarded_checker_blocks_only_within_its_guard(tmp_path):
    r = run(CHECK, f"{ROOT / 'tests' / 'plugins' / 'our_exact.py'}:guarded", "--cases", 1400,
            "--report", tmp_path / "g.json")
    rep = json.loads((tmp_path / "g.json").read_text())
    assert r.returncode == 0 and rep["false_free"] == 0
    assert rep["false_blocked"] == rep["false_blocked_within_guard"]


@pytest.mark.slow
@pytest.mark.parametrize("func, categories", [
    ("eps_parallel", {"near_parallel", "short_segment"}),
    ("strict_compare", {"face_touch", "edge_touch", "corner_touch", "endpoint_on_surface"}),
    ("entry_only", {"inside", "zero_length", "endpoint_on_surface"}),
    ("float32_boxes", {"float32_box"}),
])
def test_each_defect_is_caught_in_its_categories(tmp_path, func, categories):
    r, rep = audit(tmp_path, func)
    assert r.returncode == 1 and rep["false_free"] > 0, r.stdout
    flagged = {c for c, v in rep["categories"].items() if v["false_free"]}
    assert categories <= flagged, flagged
    assert "FALSE FREE" in r.stdout
    f = getattr(_module(), func)
    shown = 0
    for cat, v in rep["categories"].items():
        assert len([e for e in v["examples"] if e["kind"] == "false_free"]) <= 3
        for ex in v["examples"]:
            box = np.array(ex["block"])
            got = f(np.array(ex["p0"]), np.array(ex["p1"]), box)
            assert got == ex["returned"]                      # it really says that ...
            truth = hits(np.array(ex["p0"]), np.array(ex["p1"]), box[None, :6])[0][0]
            assert truth == (ex["truth"] == "collides") != got or ex["kind"] == "false_blocked"  # ... and it is wrong
            assert ex["call"].startswith(f"{func}(np.array(")
            assert eval(ex["call"], {"np": np, func: f}) == got   # the printed call reproduces it
            shown += 1
    assert shown > 0


@pytest.mark.slow
@pytest.mark.parametrize("args, needle", [
    (["{checkers}:always_raises"], "raised or returned no truth value on every one"),
    (["{checkers}:nothing_here"], "has no 'nothing_here'"),
    (["nope.py:f"], "nope.py: no such file"),
    (["{checkers}:correct", "--cases", "0"], "--cases must be"),
    (["{checkers}:correct", "--signature", "other"], "invalid choice"),
    (["{checkers}:np"], "not a function"),
])
def test_bad_input(tmp_path, args, needle):
    r = run_here(CHECK, *[a.format(checkers=CHECKERS) for a in args], "--cases", 50) if "--cases" not in args else \
        run_here(CHECK, *[a.format(checkers=CHECKERS) for a in args])
    assert_bad_input(r, needle)
