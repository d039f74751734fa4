"""The limit sweep of bench_execution: one row per map, one cell per value, a slower cell marked."""
import re
import types

from sim.bench import execution


def _durations(table: str) -> list[float]:
    row = table.strip().splitlines()[-1]
    return [float(x) for x in re.findall(r"([0-9.]+) s \(", row)]


def test_a_max_sweep_times_each_value():
    table = execution.limit_sweep(["single_cube"], "a_max", [1.0, 4.0])
    assert table.splitlines()[0] == "| map | a_max 1 | a_max 4 |"
    slow, fast = _durations(table)
    assert fast < slow          # single_cube's blend is acceleration-bound at a_max 1
    assert "slower" not in table


def test_a_slower_cell_is_marked(monkeypatch):
    durations = iter([5.0, 6.0, 4.0])
    monkeypatch.setattr(execution, "time_blended",
                        lambda *args, **kw: types.SimpleNamespace(duration=next(durations)))
    table = execution.limit_sweep(["single_cube"], "j_max", [5.0, 10.0, 20.0])
    cells = table.strip().splitlines()[-1].split("|")[2:-1]
    assert ["slower" in c for c in cells] == [False, True, False]
