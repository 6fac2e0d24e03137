"""The run-up plot draws what it is given: each curve over the speeds and
the measured points on the left; on the right each mode as a horizontal
line at its frequency, each mesh order as the ray f = order x speed from the
origin and each measured speed as a vertical line; one PNG is written."""
import matplotlib.figure
import numpy as np

from reducer_fmu.analysis.plots import run_up_plot


def test_run_up_plot_draws_its_curves_points_modes_and_orders(tmp_path, monkeypatch):
    saved = []
    real = matplotlib.figure.Figure.savefig

    def keep(fig, *a, **kw):
        saved.append(fig)
        return real(fig, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    speeds = np.arange(400.0, 2201.0, 100.0)
    curves = {"a": 1e-5 * speeds, "b": 2e-5 * speeds}
    measured = [(500.0, 0.01), (1500.0, 0.02)]
    modes, orders = {"a": 235.0, "b": 166.0}, {"1 f_m1": 0.24, "1 f_m2": 0.056}
    f = run_up_plot(tmp_path / "sub" / "r.png", speeds_rpm=speeds, curves=curves, measured=measured,
                    modes_hz=modes, orders=orders, title="t", ylabel="p-p")
    assert f.exists() and f.stat().st_size > 0 and len(saved) == 1
    left, right = saved[0].axes[:2]
    lines = {ln.get_label(): ln for ln in left.get_lines()}
    for lab, ys in curves.items():
        np.testing.assert_array_equal(lines[lab].get_xdata(), speeds)
        np.testing.assert_array_equal(lines[lab].get_ydata(), ys)
    np.testing.assert_array_equal(lines["measured"].get_xdata(), [500.0, 1500.0])
    np.testing.assert_array_equal(lines["measured"].get_ydata(), [0.01, 0.02])
    data = [(np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)) for ln in right.get_lines()]
    horizontal = sorted(y[0] for x, y in data if y[0] == y[-1] and y[0] > 0)
    vertical = sorted(x[0] for x, y in data if x[0] == x[-1] and x[0] > 0)
    rays = sorted(y[-1] / x[-1] for x, y in data if x[0] == 0.0 and y[0] == 0.0 and x[-1] > 0)
    assert horizontal == sorted(modes.values())
    assert vertical == [500.0, 1500.0]
    np.testing.assert_allclose(rays, sorted(orders.values()), rtol=1e-12)
    assert right.get_ylim() == (0.0, 1.6 * 235.0)
