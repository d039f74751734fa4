"""scripts/plot_blend.py: a picture of one map's blended execution, bad outputs refused first."""
import numpy as np
import pytest
from PIL import Image

from cli import ROOT, run

PLOT_BLEND = ROOT / "scripts" / "plot_blend.py"


@pytest.mark.slow
def test_plot_blend_writes_a_png(tmp_path):
    out = tmp_path / "blend.png"
    r = run(PLOT_BLEND, "--map", "single_cube", "--view", "xz", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "lower bound" in r.stdout
    img = np.asarray(Image.open(out).convert("RGB")).astype(float)
    assert img.std() > 10


def test_plot_blend_refuses_a_directory_as_output_before_planning(tmp_path):
    r = run(PLOT_BLEND, "--map", "single_cube", "--out", tmp_path)
    assert r.returncode == 2 and "not a regular file" in r.stderr and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []
