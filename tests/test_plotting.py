"""plot_branch: stable solid, unstable dashed, special points marked, PNG written."""
import types

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from casfsi.plotting import _runs, branch_xy, plot_branch, save_plot  # noqa: E402


def fake_branch():
    """A hand-made branch of x' = λ + x² (λ = −x²), stable for x < 0, with its LP at 0:
    only the Branch contract (points, special) is used, no continuation."""
    xs = np.linspace(-1.0, 1.0, 21)
    pts = []
    for x in xs:
        stab = types.SimpleNamespace(stable=bool(x < 0), n_unstable=int(x > 0))
        pts.append(types.SimpleNamespace(
            u=np.array([x]), lam=-x * x, params={"lam": -x * x, "k": 2.0},
            record={"amplitude": {"x": abs(x)}, "max": {"x": x}, "min": {"x": x},
                    "norm": abs(x)},
            stability=stab))
    kind = types.SimpleNamespace(value="LP")
    special = [types.SimpleNamespace(kind=kind, index=10, point=pts[10])]
    return types.SimpleNamespace(points=pts, special=special, param="lam")


def test_branch_xy_quantities():
    br = fake_branch()
    x, y, stable = branch_xy(br, y="max:x")
    np.testing.assert_array_equal(y, np.linspace(-1, 1, 21))  # copied values: exact
    np.testing.assert_array_equal(x, -np.linspace(-1, 1, 21) ** 2)
    assert stable.sum() == 10
    _, y2, _ = branch_xy(br, y=lambda pt: 2 * pt.record["norm"])
    np.testing.assert_array_equal(y2, 2 * np.abs(np.linspace(-1, 1, 21)))
    with pytest.raises(ValueError, match="unknown y 'w1,1'"):
        branch_xy(br, y="w1,1")
    with pytest.raises(ValueError, match="unknown x 'flow.U'"):
        branch_xy(br, x="flow.U")


def test_line_styles_markers_and_png(tmp_path):
    br = fake_branch()
    ax = plot_branch([br], y="x", x_scale=2.0)
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 1]
    solid = [ln for ln in lines if ln.get_linestyle() == "-"]
    dashed = [ln for ln in lines if ln.get_linestyle() == "--"]
    assert len(solid) == 1 and len(dashed) == 1
    # solid between stable points only: x = −1 … −0.1 (10 points); dashed from x = −0.1 (the
    # shared end point) to 1 (12 points); x scaled by 2
    assert len(solid[0].get_xdata()) == 10
    np.testing.assert_allclose(solid[0].get_xdata(), 2.0 * -np.linspace(-1, -0.1, 10) ** 2)
    np.testing.assert_allclose(dashed[0].get_ydata(), np.abs(np.linspace(-0.1, 1, 12)))
    marks = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 1 and ln.get_label() == "LP"]
    assert len(marks) == 1 and marks[0].get_xdata()[0] == 0.0
    assert any(t.get_text() == "LP" for t in ax.texts)
    # labels with units (casfsi.units): the example quantities are non-dimensional
    assert ax.get_xlabel() == "lam × 2 (–)" and ax.get_ylabel() == "|x| (–)"
    out = tmp_path / "diagram.png"
    ax.figure.savefig(out, dpi=80)
    assert out.stat().st_size > 1000
    with pytest.raises(ValueError, match="x_scale"):
        plot_branch(br, x_scale="cubic")


def test_runs_split_at_losses_of_stability():
    # a segment is solid only between two stable points; polylines share end points
    assert _runs([True, True, False, False, True]) == [(0, 2, True), (1, 5, False)]
    assert _runs([True, True, True]) == [(0, 3, True)]
    assert _runs([False]) == [(0, 1, False)] and _runs([]) == []


def test_save_plot_writes_and_closes(tmp_path):
    import matplotlib.pyplot as plt
    n_open = len(plt.get_fignums())
    out = save_plot(fake_branch(), tmp_path / "b.png", y="norm")
    assert out.exists() and out.stat().st_size > 1000
    assert len(plt.get_fignums()) == n_open
