"""The run-up plot draws its curves, the measured points and the Campbell
diagram into one PNG of the expected size."""
import matplotlib.image as mpimg
import numpy as np

from reducer_fmu.analysis.plots import run_up_plot


def test_run_up_plot_writes_one_png(tmp_path):
    speeds = np.arange(400.0, 2201.0, 100.0)
    f = run_up_plot(tmp_path / "sub" / "r.png", speeds_rpm=speeds,
                    curves={"a": 1e-5 * speeds, "b": 2e-5 * speeds}, measured=[(500.0, 0.01), (1500.0, 0.02)],
                    modes_hz={"a": 235.0, "b": 166.0}, orders={"1 f_m1": 0.24, "1 f_m2": 0.056},
                    title="t", ylabel="p-p")
    img = mpimg.imread(f)
    assert img.shape[:2] == (round(4.8 * 110), round(12 * 110))
