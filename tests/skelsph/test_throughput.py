"""The throughput study times fluid in motion: its window starts mid-collapse and holds list rebuilds."""

from skelsph.studies.throughput import A, measure_throughput, t_start


def test_throughput_window_is_in_motion():
    perf = measure_throughput({"2d_0.5k": ("dam_break_2d", A / 16)}, steps=20, threads=(1,))
    rows = {r["implementation"]: r for r in perf["rows"]}
    assert set(rows) == {"reference", "numba"}
    for r in rows.values():
        assert abs(r["t_start"] - t_start()) < 1e-12
        assert r["front_start"] > 1.2  # the surge front has left the column (Z = 1 at rest; Martin & Moyce ~1.45)
    assert rows["reference"]["list_rebuilds_per_step"] == 1.0
    assert 0 < rows["numba"]["list_rebuilds_per_step"] < 1  # Verlet lists rebuilt inside the window, not every step
