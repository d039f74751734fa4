"""The scale benchmark's end-to-end series: run_sim in a process of its own on worlds that cannot
be merged, its stages timed from its own progress lines."""
import numpy as np
import pytest

from planners.geometry.merge import merge_boxes
from sim.bench import scale


def test_dust_cannot_merge_and_the_point_cloud_is_voxels():
    m, start, goal = scale.dust(5000, np.random.default_rng(1))
    assert 4990 <= len(m.blocks) <= 5000 and len(merge_boxes(m.blocks)) >= len(m.blocks) - 10   # a few may touch
    cloud, a, b = scale.point_cloud(np.random.default_rng(2), points=20_000)
    sizes = cloud.blocks[:, 3:] - cloud.blocks[:, :3]
    assert np.allclose(sizes, 0.03) and len(merge_boxes(cloud.blocks)) < len(cloud.blocks)


@pytest.mark.slow
def test_an_end_to_end_row_times_every_stage_of_one_run():
    m, start, goal = scale.dust(2000, np.random.default_rng(3))
    row = scale.end_to_end(m, start, goal, "astar")
    assert row["exit"] == 0 and 1990 <= row["boxes"] <= 2000 and row["peak_rss_mb"] > 50
    stages = [row[k] for k in row if k.endswith("_s") and k not in ("total_s", "plan_time_s")]
    assert {"setup_s", "plan_s", "verify_s", "execute_s"} <= set(row)
    assert sum(stages) == pytest.approx(row["total_s"]) and 0 < row["plan_time_s"] < row["total_s"]
    assert f"| dust2000 | {row['boxes']:,} | astar |" in scale.end_to_end_markdown([row])
    pictured = scale.end_to_end(m, start, goal, "astar", render=True)
    assert pictured["exit"] == 0 and pictured["render_s"] > 0 and pictured["world"] == "dust2000 (pictures)"
    assert sum(pictured[k] for k in pictured if k.endswith("_s") and k not in ("total_s", "plan_time_s")) \
        == pytest.approx(pictured["total_s"])


def test_the_long_path_is_free_and_has_no_collinear_run():
    import maps
    from planners.collision import segments_free
    from planners.geometry.polyline import turning_vertices

    p = scale.zigzag_path(5001)
    assert segments_free(maps.load_map("room"), p[:-1], p[1:]).all()
    assert len(turning_vertices(p)) == len(p)


@pytest.mark.slow
def test_validate_rows_time_each_file_format():
    rows = scale.validate_rows(points=3000)
    assert [r["exit"] for r in rows] == [0, 0, 0] and all(r["peak_rss_mb"] > 50 for r in rows)
    assert ".json" in scale.validate_markdown(rows)


def test_repeated_runs_give_their_medians():
    runs = [{"world": "w", "total_s": t, "plan_s": p, "peak_rss_mb": r, "exit": e, "plan_time_s": 0.1}
            for t, p, r, e in ((3.0, 1.0, 100.0, 0), (1.0, None, 300.0, 0), (2.0, 3.0, 200.0, 1))]
    row = scale.median_row(runs)
    assert row["total_s"] == 2.0 and row["peak_rss_mb"] == 200.0 and row["plan_s"] == 2.0
    assert row["exit"] == 1 and row["runs"] == 3 and row["world"] == "w"
