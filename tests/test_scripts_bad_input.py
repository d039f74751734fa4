"""Every script answers bad command-line input with one line on stderr and exit 2, within a few
seconds, and never a traceback. The table runs in this process (``run_here``: the scripts'
own code, no interpreter start-up); the first row of each script also runs as a process."""
import shlex
import time

import pytest

from cli import ROOT, assert_bad_input, run, run_here

S = ROOT / "scripts"
PLUGIN = f"{ROOT / 'tests' / 'plugins' / 'straight.py'}:StraightLine"

def _cases() -> list[tuple[str, list[str], str]]:
    """The table in tests/data/bad_script_input.tsv: script, its arguments (shell words), what
    its one line of stderr must say. ``{plugin}``, ``{notviewer}``, ``{checker}``,
    ``{checkerfile}`` and ``{pathfile}`` stand for files the test makes."""
    rows = []
    for line in (ROOT / "tests" / "data" / "bad_script_input.tsv").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            script, args, needle = line.split("\t")
            rows.append((script, shlex.split(args), needle))
    return rows


CASES = _cases()


FIRST_OF_EACH = [c for k, c in enumerate(CASES) if c[0] not in {d[0] for d in CASES[:k]}]


def _names(tmp_path) -> dict:
    (tmp_path / "page.html").write_text("<html><body>hello</body></html>")
    import shutil

    shutil.copy(ROOT / "tests" / "plugins" / "checkers.py", tmp_path / "mine.py")
    (tmp_path / "p.csv").write_text("x,y,z\n1,5,1.5\n9,7,1.5\n")   # the room's start and goal
    return {"notviewer": tmp_path / "page.html", "plugin": PLUGIN, "checker": f"{tmp_path / 'mine.py'}:correct",
            "checkerfile": tmp_path / "mine.py", "pathfile": tmp_path / "p.csv"}


@pytest.mark.parametrize("script, args, needle", CASES, ids=[f"{c[0]}:{' '.join(c[1])[:40]}" for c in CASES])
def test_bad_input_is_one_line_and_exit_2(tmp_path, script, args, needle):
    names = _names(tmp_path)
    t0 = time.perf_counter()
    r = run_here(S / script, *[a.format(**names) for a in args], cwd=tmp_path)
    assert_bad_input(r, needle)
    assert time.perf_counter() - t0 < 30


@pytest.mark.slow
@pytest.mark.parametrize("script, args, needle", FIRST_OF_EACH, ids=[c[0] for c in FIRST_OF_EACH])
def test_bad_input_as_a_process_too(tmp_path, script, args, needle):
    names = _names(tmp_path)
    r = run(S / script, *[a.format(**names) for a in args], cwd=tmp_path, timeout=60, process=True)
    assert_bad_input(r, needle)


@pytest.mark.slow
def test_bench_scale_children_ignore_a_maps_folder_in_the_working_directory(tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "__init__.py").write_text("raise ImportError('the wrong maps package')\n")
    import os

    from sim.bench import scale
    old = os.getcwd()
    try:
        os.chdir(tmp_path)
        rows = scale.run_all([("forest", 100)])
    finally:
        os.chdir(old)
    assert rows and rows[0]["boxes"] == 100
