"""Figures fit for a paper: axis labels with units read back from the generic plots, labels of
nearby special points that do not overlap, 300 dpi PNG and vector PDF/SVG.

Independent sources: the SI units of the quantities (Ω rad/s, U m/s, Pa, plate coordinates
in m, w/h and the example systems non-dimensional, ``docs/physics.md``); the PNG
specification (the pHYs chunk holds pixels per metre, 300 dpi = 11811 px/m) and the PDF/SVG
file signatures; matplotlib's own renderer for the label boxes (display units).
"""
from __future__ import annotations

import re
import struct
from types import SimpleNamespace as NS

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from casfsi.units import axis_label  # noqa: E402

UNIT = re.compile(r"\(([^()]+)\)$")


def unit(label: str) -> str:
    """The unit in the trailing parentheses of an axis label (fails when there is none)."""
    m = UNIT.search(label)
    assert m, f"no unit in parentheses in {label!r}"
    return m.group(1)


@pytest.mark.parametrize("name, label", [
    ("flow.Omega", "Ω (rad/s)"), ("flow.U", "U (m/s)"), ("flow.ratio", "χ (–)"),
    ("damping.zeta", "ζ (–)"), ("pressure.p_mean", "p̄ (Pa)"), ("Omega", "Ω (rad/s)"),
    ("w1,1", "w1,1 (m)"), ("w1,1_dot", "ẇ1,1 (m/s)"), ("w1,1/h", "w1,1/h (–)"),
    ("w_1_1/h", "w1,1/h (–)"), ("max:x", "max x (–)"), ("min:w2,1", "min w2,1 (m)"),
    ("norm", "‖x‖ (–)"), ("pressure.a_p[2]", "a_p,2 (Pa)"),
    ("w/h@x=0.5,y=0.5", "w/h at x=0.5,y=0.5 (–)"), ("structure.preload_Nx", "Nₓ (N/m)"),
])
def test_axis_label_table(name, label):
    assert axis_label(name) == label


def test_declared_units_override_the_table():
    # System.units (flat) and a JSON summary's grouped "units" both override the table
    assert axis_label("x", {"x": "m"}) == "x (m)"
    assert axis_label("max:x", {"x": "m"}) == "max x (m)"
    from casfsi.units import units_of
    assert units_of({"parameters": {"F": "N"}, "states": {"x": "m"}}) == {"F": "N", "x": "m"}
    assert units_of(NS(units={"flow.U": "mm/s"})) == {"flow.U": "mm/s"}
    from casfsi.charts import axis_label as chart_label   # the old import keeps working
    assert chart_label("flow.U") == "U (m/s)"


# ---------------------------------------------------------------------- generic plots
@pytest.fixture(scope="module")
def duffing_response():
    """Frequency response of the hardening Duffing oscillator (x'' + 2ζx' + x + x³ = F cos Ωt,
    ζ = 0.05, F = 0.3), Ω from 0.5 to 2.5 rad/s: two folds."""
    from casfsi.continuation import ContinuationSettings
    from casfsi.continuation.periodic import frequency_response
    from casfsi.dynamics.examples import duffing
    s = duffing(compile=False, F=0.3)
    fr = frequency_response(s, 0.5, 2.5, ntst=20,
                            settings=ContinuationSettings(ds=0.05, ds_max=0.2, max_steps=300))
    return s, fr.branch


def test_frequency_response_axes_carry_units(duffing_response, tmp_path):
    from casfsi.plotting import plot_branch
    _, br = duffing_response
    assert [sp.kind.value for sp in br.special].count("LP") == 2
    ax = plot_branch(br, y="x")
    assert ax.get_xlabel() == "Ω (rad/s)"
    assert ax.get_ylabel() == "max |x| (–)"          # periodic orbits: max over the period
    ax2 = plot_branch(br, y="norm", units={"Omega": "rad/s"})
    assert unit(ax2.get_ylabel()) == "–" and ax2.get_ylabel().startswith("‖x‖")
    # the LP labels of a drawn figure are inside the axes and apart
    boxes = _label_boxes(ax)
    assert len(boxes) == 2 and not boxes[0].overlaps(boxes[1])
    plt.close("all")


def test_frequency_response_two_branches_one_legend_entry_each(duffing_response):
    from casfsi.plotting import plot_branch
    _, br = duffing_response
    ax = plot_branch([br, br], y="x", names=["up", "down"])
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts.count("up") == 1 and texts.count("down") == 1
    assert texts[:2] == ["up", "down"]
    plt.close(ax.figure)


def test_simulate_figure_labels_and_transient_dropped(tmp_path):
    """The simulate figure: t (s) on the time history, units on every axis, and the first half
    of the recorded periods left out of the section (no --transient given)."""
    from casfsi.commands.simulate import _plot
    from casfsi.dynamics.examples import linear_oscillator
    from casfsi.dynamics.integrate import simulate
    s = linear_oscillator(compile=False)
    tr = simulate(s, [0.0, 0.0], s.defaults, periods=20, samples_per_period=16)
    fig = _plot(tr, s, ["x"], tmp_path / "sim.png", 16, 0.0)
    th, phase, spec, sec = fig.axes
    assert th.get_xlabel() == "t (s)" and th.get_ylabel() == "x (–)"
    assert spec.get_xlabel() == "ω / Ω (–)" and unit(spec.get_ylabel()) == "–"
    for ax in (phase, sec):
        assert ax.get_xlabel() == "x (–)" and ax.get_ylabel() == "xd (–)"
    n_strobe = tr.t[::16].size                       # 21 section crossings t = 0, T, ..., 20 T
    dots = sec.lines[0].get_xdata()
    assert n_strobe == 21 and dots.size == n_strobe - n_strobe // 2
    assert "dropped as transient" in sec.get_title()
    # the dots kept are the last crossings: the steady state, x(kT) of the forced response
    np.testing.assert_allclose(dots, tr.x[::16, 0][n_strobe // 2:])
    plt.close(fig)


def test_chart_and_torus_plots_carry_units():
    from casfsi.charts import stability_chart
    from casfsi.torus_plots import plot_torus, plot_torus_branch
    curve = {"kind": "PD", "status": "done", "params": {"flow.Omega": [6.0, 6.5, 7.0],
                                                         "flow.U": [6.0, 6.4, 6.9]},
             "special_points": []}
    chart = stability_chart([curve])
    assert chart.ax.get_xlabel() == "Ω (rad/s)" and chart.ax.get_ylabel() == "U (m/s)"
    tb = _fake_torus_branch()
    ax = plot_torus(tb, "w1,1", "w1,1_dot", indices=[0])
    assert ax.get_xlabel() == "w1,1 (m)" and ax.get_ylabel() == "ẇ1,1 (m/s)"
    axes = plot_torus_branch(tb)
    assert axes[1].get_xlabel() == "Ω (rad/s)" and unit(axes[0].get_ylabel()) == "m"
    plt.close("all")


def _fake_torus_branch():
    """A TorusBranch stand-in: two circles of radius r in (w1,1, ẇ1,1)."""
    class Circle:
        def __init__(self, lam, r):
            self.lam, self.r, self.stable, self.rotation_number = lam, r, True, 0.1

        def points(self, n):
            th = np.linspace(0, 2 * np.pi, n, endpoint=False)
            return np.column_stack([self.r * np.cos(th), self.r * np.sin(th)])

    class TB:
        labels, param, amplitude_label = ("w1,1", "w1,1_dot"), "flow.Omega", "w1,1"
        tori = [Circle(6.0, 1e-3), Circle(6.1, 2e-3)]
        start = {"lam": 6.0, "x0": None}
        lam, amplitude = np.array([6.0, 6.1]), np.array([1e-3, 2e-3])
        rotation_number, stable = np.array([0.1, 0.1]), np.array([True, True])

        def __len__(self):
            return 2
    return TB()


def test_identification_figure_shows_relative_error_percent():
    from casfsi.commands._design_args import identification_figure
    fr = [{"label": "w1,0", "measured_hz": 40.0, "start_hz": 44.0, "fitted_hz": 40.2,
           "sigma_hz": 0.2},
          {"label": "w2,0", "measured_hz": 80.0, "start_hz": 76.0, "fitted_hz": 79.6,
           "sigma_hz": 0.4}]
    fig = identification_figure({"identification": {
        "frequencies": fr, "history": {"material.E_theta": [1.0, 2.0]},
        "design_start": {"material.E_theta": 1.0}}}, "t")
    err = fig.axes[1]
    assert unit(err.get_ylabel()) == "%"
    heights = sorted(round(p.get_height(), 9) for p in err.patches)
    # (44 − 40)/40 = +10 %, (76 − 80)/80 = −5 %, (40.2 − 40)/40 = +0.5 %, (79.6 − 80)/80 = −0.5 %
    assert heights == [-5.0, -0.5, 0.5, 10.0]
    assert {"+0.50 %", "-0.50 %"} <= {t.get_text() for t in err.texts}
    plt.close(fig)


# ---------------------------------------------------------------------- label placement
def _label_boxes(ax):
    """The text boxes (display units, matplotlib's renderer) of the special-point labels."""
    from matplotlib.text import Text

    from casfsi.plotting import LABEL_GID, _renderer
    r = _renderer(ax.figure)
    ax.get_xlim(), ax.get_ylim()
    return [Text.get_window_extent(t, r) for t in ax.texts if t.get_gid() == LABEL_GID]


def _two_special_points(dx=1e-3, dy=None):
    """A branch with an LP and a PD almost at the same place (drawn "PPD" before): the PD
    (dx, dy) away from the LP (dy = dx by default)."""
    kind = lambda v: NS(value=v)  # noqa: E731
    dy = dx if dy is None else dy
    pts = [NS(lam=v, params={"Omega": v}, record={"norm": 1 + v, "period": 1.0},
              stability=NS(stable=v < 0.5)) for v in np.linspace(0, 1, 21)]
    near = NS(lam=0.5 + dx, params={"Omega": 0.5 + dx}, record={"norm": 1.5 + dy},
              stability=NS(stable=False))
    special = [NS(kind=kind("LP"), index=10, point=pts[10]),
               NS(kind=kind("PD"), index=10, point=near)]
    return NS(points=pts, special=special, param="Omega")


def test_labels_of_nearby_special_points_do_not_overlap(tmp_path):
    from casfsi.plotting import place_labels, plot_branch, save_figure
    ax = plot_branch(_two_special_points(), y="norm")
    boxes = _label_boxes(ax)
    assert len(boxes) == 2 and not boxes[0].overlaps(boxes[1])
    # without placement the two default offsets collide: the test sees what it fixes
    for t in ax.texts:
        t.xyann = (5, 5)
        t.set_horizontalalignment("left"), t.set_verticalalignment("bottom")
    raw = _label_boxes(ax)
    assert raw[0].overlaps(raw[1])
    place_labels(ax)
    assert not _label_boxes(ax)[0].overlaps(_label_boxes(ax)[1])
    # the same after the layout of the saved figure, and deterministic
    first = [t.xyann for t in ax.texts]
    save_figure(ax.figure, tmp_path / "d.png")
    assert not _label_boxes(ax)[0].overlaps(_label_boxes(ax)[1])
    assert [t.xyann for t in ax.texts] == first
    plt.close(ax.figure)


def test_spectrum_harmonic_labels_do_not_collide():
    from casfsi.dynamics import plots
    from casfsi.dynamics.spectra import amplitude_spectrum
    t = np.linspace(0.0, 200 * np.pi, 40001)[:-1]                     # Ω = 1 rad/s, 100 T
    y = sum(np.cos(k * t) / k for k in range(1, 6))
    ax = plots.spectrum_plot(amplitude_spectrum(t, y, name="x"), 1.0)
    boxes = _label_boxes(ax)
    assert len(boxes) >= 4
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
    plt.close(ax.figure)


# ---------------------------------------------------------------------- file formats
def _png_dpi(path) -> float:
    """Horizontal resolution from the PNG pHYs chunk (pixels per metre, unit byte 1)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    i = data.index(b"pHYs")
    ppx, _, unit_byte = struct.unpack(">IIB", data[i + 4:i + 13])
    assert unit_byte == 1
    return ppx * 0.0254


def test_png_300_dpi_and_vector_formats(tmp_path):
    from casfsi.plotting import save_plot
    br = _two_special_points()
    png = save_plot(br, tmp_path / "b.png", formats=("pdf", "svg"))
    assert abs(_png_dpi(png) - 300) < 0.5
    w, h = struct.unpack(">II", png.read_bytes()[16:24])     # IHDR: width, height in px
    assert (w, h) == (round(6.4 * 300), round(4.4 * 300))
    assert (tmp_path / "b.pdf").read_bytes()[:5] == b"%PDF-"
    svg = (tmp_path / "b.svg").read_text()
    assert "<svg" in svg[:500] and "<image" not in svg              # vector, no raster
    assert save_plot(br, tmp_path / "c.pdf").read_bytes()[:5] == b"%PDF-"


def test_dynamics_and_study_writers_are_300_dpi(tmp_path):
    from casfsi.dynamics import plots
    fig, ax = plots.new_axes()
    ax.plot([0, 1], [0, 1])
    assert abs(_png_dpi(plots.save(fig, tmp_path / "a.png")) - 300) < 0.5
    from studies._common import pyplot, save_figure
    f2 = pyplot().figure()
    f2.add_subplot(111).plot([0, 1])
    files: list = []
    save_figure(f2, tmp_path / "s.png", files, log=None, formats=("svg",))
    assert abs(_png_dpi(tmp_path / "s.png") - 300) < 0.5
    assert files == [str(tmp_path / "s.png"), str(tmp_path / "s.svg")]


def test_stable_stretch_of_a_mostly_unstable_branch_stays_visible():
    """Points 10-12 stable (a solid run on top of the dashed ones) and the single stable
    point 16 (no stable segment: drawn as a dot) of a 21-point unstable branch."""
    from casfsi.plotting import plot_branch
    flags = [i in (10, 11, 12, 16) for i in range(21)]
    pts = [NS(lam=i / 20, params={"Omega": i / 20}, record={"norm": 1.0 + i / 20},
              stability=NS(stable=f)) for i, f in enumerate(flags)]
    ax = plot_branch(NS(points=pts, special=[], param="Omega"), y="norm")
    solid = [ln for ln in ax.lines if ln.get_linestyle() == "-" and len(ln.get_xdata()) > 1]
    dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    assert len(solid) == 1 and np.allclose(solid[0].get_xdata(), [0.5, 0.55, 0.6])
    assert solid[0].get_zorder() > max(ln.get_zorder() for ln in dashed)
    dots = [ln for ln in ax.lines if ln.get_marker() == "o" and ln.get_linestyle() == "None"]
    assert len(dots) == 1 and np.allclose(dots[0].get_xdata(), [0.8])
    plt.close(ax.figure)


def test_labels_stay_apart_through_a_plain_savefig_after_resizing(tmp_path):
    """The placement runs at every draw: a figure shrunk after plot_branch and written by
    matplotlib's own savefig (bbox_inches="tight", 300 dpi) keeps the labels apart."""
    from casfsi.plotting import plot_branch
    # PD 0.06 to the right of the LP at the same height: apart on the 6.4 in figure (labels
    # not moved), on top of each other once the figure is 2.5 in wide
    ax = plot_branch(_two_special_points(dx=0.06, dy=0.0), y="norm")
    assert [t.xyann for t in ax.texts] == [(5, 5), (5, 5)]
    ax.figure.set_size_inches(2.5, 2.0)
    ax.figure.savefig(tmp_path / "small.png", dpi=300, bbox_inches="tight")
    ax.figure.canvas.draw()                 # the boxes as drawn at the figure's own dpi
    boxes = _label_boxes(ax)
    assert not boxes[0].overlaps(boxes[1])
    # without the placement at draw time the two labels collide at this size
    for artist in list(ax.artists):
        artist.remove()
    for t in ax.texts:
        t.xyann = (5, 5)
        t.set_horizontalalignment("left"), t.set_verticalalignment("bottom")
    ax.figure.canvas.draw()
    boxes = _label_boxes(ax)
    assert boxes[0].overlaps(boxes[1])
    plt.close(ax.figure)
