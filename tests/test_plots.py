"""runtime/plots.py on synthetic runs: long runs plot a bounded number of points (thinned lines, min/max
envelopes), the gamma panel clips spikes and counts them, verdict events get a zoom, platforms an
orientation plot, spatial robots three projections."""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest

from pvfc.modeling.spec import load_spec
from pvfc.runtime import plots
from pvfc.runtime.analysis import Analyzer
from pvfc.runtime.scenario import default_scenario_path, load_scenarios


@pytest.fixture()
def figures(monkeypatch):
    """Every figure plots._save writes: (path, points drawn in it, its axes) — counted before it is closed."""
    saved = []
    original = plots._save

    def spy(fig, path):
        saved.append((path, drawn_points(fig), list(fig.axes)))
        return original(fig, path)

    monkeypatch.setattr(plots, "_save", spy)
    return saved


def drawn_points(fig) -> int:
    n = 0
    for ax in fig.axes:
        n += sum(len(line.get_xdata()) for line in ax.lines)
        n += sum(len(path.vertices) for c in ax.collections for path in c.get_paths())
    return n


def long_signals(n: int, duration: float, cables: int = 4) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, duration, n)
    T = 10.0 + 5.0 * np.sin(2 * np.pi * t[:, None] / 7.0 + np.arange(cables))
    return {"t": t, "T": T}


def test_thin_index_and_envelope_are_bounded():
    idx = plots.thin_index(3_600_001)
    assert idx.size <= plots.MAX_LINE_POINTS + 1 and idx[0] == 0 and idx[-1] == 3_600_000
    assert np.array_equal(plots.thin_index(10), np.arange(10))
    t = np.linspace(0, 3600, 3_600_001)
    v = np.sin(t)
    v[1_800_000] = 50.0  # one spike: an envelope keeps it, a thinned line would likely not
    tb, lo, hi = plots.envelope(t, v)
    assert tb.size <= plots.ENVELOPE_BINS and hi.max() == 50.0 and lo.min() == pytest.approx(-1.0, abs=1e-6)


def test_long_run_tensions_are_an_envelope_with_limits(tmp_path, figures):
    """3.6 M samples (3600 s at 1 kHz): drawn as min/max bands, a bounded number of points, quickly."""
    sig = long_signals(3_600_001, 3600.0)
    start = time.perf_counter()
    out = plots.plot_tensions(sig, np.zeros(4), np.full(4, 60.0), "long", tmp_path / "long.png")
    elapsed = time.perf_counter() - start
    assert out.is_file() and elapsed < 20.0
    _, points, (ax,) = figures[-1]
    assert points < 4 * 4 * (plots.ENVELOPE_BINS + 2) + 100  # 4 bands of ~2 x bins vertices, the limit lines
    assert len(ax.collections) == 4 and "min-max per" in ax.get_title()
    assert sorted(line.get_ydata()[0] for line in ax.lines) == [0.0, 60.0]  # the limits


def test_short_run_tensions_are_lines(tmp_path, figures):
    plots.plot_tensions(long_signals(2001, 2.0), np.zeros(4), np.full(4, 60.0), "short", tmp_path / "s.png")
    ax = figures[-1][2][0]
    assert not ax.collections and len(ax.lines) == 4 + 2


def test_a_verdict_event_gets_a_zoom(tmp_path, figures):
    sig = long_signals(10_001, 10.0)
    sig["T"][20:30, 0] = -1.0   # a violation at t = 0.02 s, invisible on the 10-s axis
    metrics = {"tension_first_violation_time": 0.02, "first_contact_time": 4.0}
    plots.plot_tensions(sig, np.zeros(4), np.full(4, 60.0), "events", tmp_path / "e.png", metrics)
    axes = figures[-1][2]
    assert len(axes) == 3
    assert "first tension violation" in axes[1].get_title() and "first wall contact" in axes[2].get_title()
    lo, hi = axes[1].get_xlim()
    assert lo <= 0.02 <= hi and hi - lo < 0.2
    plots.plot_tensions(sig, np.zeros(4), np.full(4, 60.0), "none", tmp_path / "n.png",
                        {"tension_first_violation_time": float("nan"), "first_contact_time": None})
    assert len(figures[-1][2]) == 1


def gamma_signals(n: int) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 100.0, n)
    rng = np.random.default_rng(0)
    gamma = 1.0 + 0.1 * np.sin(t)
    spikes = rng.choice(n, 7, replace=False)
    gamma[spikes[:4]], gamma[spikes[4:]] = 600.0, -600.0
    lo, hi = np.full(n, -3.0) + 0.1 * np.sin(t), np.full(n, 4.0)
    band = np.column_stack([lo + 1, hi - 1])
    return {"t": t, "gamma": gamma, "gamma_min": lo, "gamma_max": hi, "gamma_paper": band, "gamma_ball": band}


def test_gamma_spikes_are_clipped_and_counted(tmp_path, figures):
    plots.plot_gamma(gamma_signals(50_001), "spikes", tmp_path / "g.png")
    _, points, (zoom, whole) = figures[-1]
    lo, hi = whole.get_ylim()
    assert -10.0 < lo < -3.0 and 4.0 < hi < 10.0   # the box and gamma, not the +-600
    labels = whole.get_legend_handles_labels()[1]
    assert "gamma used: 4 samples above the axis" in labels and "gamma used: 3 samples below the axis" in labels
    assert points < 40 * plots.MAX_LINE_POINTS


def test_gamma_range_ignores_rare_values():
    v = np.r_[np.linspace(-2, 2, 1000), 600.0, -600.0, np.nan, np.inf]
    lo, hi = plots.gamma_range(v)
    assert -3 < lo < -2 and 2 < hi < 3


def test_energy_removed_has_one_axis_per_run(tmp_path, figures):
    def result(name, duration):
        t = np.linspace(0, duration, 20_001)
        return SimpleNamespace(scenario=SimpleNamespace(name=name, duration=duration, wall=None, ideal_io=False,
                                                        mismatch=None),
                               signals={"t": t, "E_stored": np.ones_like(t), "E_removed_total": 1e-3 * t})
    out = plots.plot_energy_drift(load_spec("seed"), [result("a", 600.0), result("b", 3600.0)], tmp_path)
    assert out["energy removed by the guard"].is_file()
    axes = figures[-1][2]
    assert len(axes) == 2 and [ax.get_xlim()[1] < 1000 for ax in axes] == [True, False]


def platform_signals(spec, sc, n=3001):
    """A synthetic run of a spec: q on the start, turning a bit; what the plots read."""
    a = Analyzer(spec)
    p = sc.parameter_vector(spec)
    q0, _ = sc.initial_state(spec)
    t = np.linspace(0.0, 3.0, n)
    q = q0 + 0.01 * np.sin(t)[:, None]
    return {"t": t, "q": q, "x": q[:, 0], "y": q[:, 1]}, p, a


def test_spatial_path_has_three_projections_and_platforms_an_orientation_plot(tmp_path, figures):
    spec = load_spec("spatial8")
    sc = load_scenarios(spec, default_scenario_path(spec, "spatial8")).select(["spatial8_offpath"])[0]
    sig, p, a = platform_signals(spec, sc)
    plots.plot_path(spec, sig, p, sc.wall_vector(), "path", tmp_path / "p.png")
    axes = figures[-1][2]
    assert [ax.get_xlabel()[0] + ax.get_ylabel()[0] for ax in axes] == ["xy", "xz", "yz"]
    assert plots.task_point_name(spec) == "platform reference point"
    o = a.orientation(p)
    plots.plot_orientation(o, sig, "orientation", tmp_path / "o.png", tolerance=0.01)
    err_ax = figures[-1][2][1]
    assert err_ax.get_yscale() == "log"
    assert err_ax.lines[0].get_ydata()[0] == pytest.approx(o.error(sig["q"][:1])[0])
