"""import_mesh.py and make_example_mesh.py never destroy an input and answer bad input in one line."""
import pytest

from cli import ROOT, assert_bad_input, run

IMPORT = ROOT / "scripts" / "import_mesh.py"
MAKE = ROOT / "scripts" / "make_example_mesh.py"


def test_make_example_mesh_refuses_unknown_formats_and_keeps_the_file(tmp_path):
    keep = tmp_path / "keep.xyz"
    keep.write_text("precious\n")
    assert_bad_input(run(MAKE, keep), "unknown mesh format .xyz")
    assert keep.read_text() == "precious\n"
    assert_bad_input(run(MAKE), "the following arguments are required: out")
    r = run(MAKE, "--help")
    assert r.returncode == 0 and "usage" in r.stdout


@pytest.mark.slow
def test_import_mesh_never_writes_over_its_mesh_and_checks_its_numbers(tmp_path):
    mesh = tmp_path / "b.stl"
    assert run(MAKE, mesh).returncode == 0
    before = mesh.read_bytes()
    assert_bad_input(run(IMPORT, mesh, "--pitch", "0.5", "--out", mesh), "would replace the mesh")
    assert mesh.read_bytes() == before
    for args, needle in ((["--pitch", "nan"], "--pitch must be"), (["--pitch", "0.5", "--max-voxels", "0"], "at least 1"),
                         (["--pitch", "0.5", "--max-voxels", "-1"], "at least 1"),
                         (["--pitch", "0.5", "--max-voxels", "nan"], "at least 1, got nan"),
                         (["--pitch"], "expected one argument")):
        assert_bad_input(run(IMPORT, mesh, *args, "--out", tmp_path / "m.txt"), needle)
