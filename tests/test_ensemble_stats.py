"""Ensemble statistics read block by block: envelopes, dispersion, convergence, plots."""

import json
import math
import re

import numpy as np
import pytest

from drillopt.uq.ensemble import EnsembleStatistics, convergence_curve, ensemble_statistics
from drillopt.uq.plots import (
    DISPLAY_UNITS,
    LABELS,
    plot_convergence,
    plot_dispersion,
    plot_envelope,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
N, T = 257, 5003


def _mu(t):
    return 2.0 + np.sin(t)


def _sigma(t):
    return 0.1 + 0.05 * np.cos(3.0 * t)


@pytest.fixture(scope="module")
def ensemble():
    """N realisations on T samples: per-instant varying mean and spread, skewed noise."""
    rng = np.random.default_rng(20090601)
    t = np.linspace(0.0, 20.0, T)
    z = rng.standard_normal((N, T)) + 0.5 * (rng.exponential(size=(N, T)) - 1.0)
    y = _mu(t) + _sigma(t) * z
    return t, y


class CountingArray:
    """Array stand-in recording every slice read (its key and the size of what it returns)."""

    def __init__(self, data):
        self._data = data
        self.shape = data.shape
        self.reads = []

    def __getitem__(self, key):
        out = np.array(self._data[key])
        self.reads.append((key, out.size))
        return out


# --------------------------------------------------------------------------------------------
# statistics against numpy
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("block", [1000, 7, 2048, T])
def test_statistics_equal_numpy(ensemble, block):
    t, y = ensemble
    levels = (0.0, 0.025, 0.5, 0.975, 1.0)
    s = ensemble_statistics(y, t, name="rop", levels=levels, block=block)
    assert s.name == "rop" and s.n == N
    np.testing.assert_array_equal(s.time, t)
    mean = np.mean(y, axis=0)
    std = np.std(y, axis=0, ddof=1)
    np.testing.assert_allclose(s.mean, mean, rtol=1e-15, atol=0)
    np.testing.assert_allclose(s.std, std, rtol=1e-15, atol=0)
    # the same numpy function on the same numbers: exactly equal
    q = np.quantile(y, levels, axis=0)
    assert list(s.quantiles) == list(levels)
    for i, level in enumerate(levels):
        np.testing.assert_array_equal(s.quantiles[level], q[i])
    np.testing.assert_array_equal(s.quantiles[0.0], y.min(axis=0))
    np.testing.assert_array_equal(s.quantiles[1.0], y.max(axis=0))
    disp = std / np.abs(mean)
    np.testing.assert_allclose(s.dispersion, disp, rtol=1e-15, atol=0)
    assert s.window == (0.0, 20.0)
    assert s.max_dispersion == pytest.approx(disp.max(), rel=1e-15)
    assert s.mean_dispersion == pytest.approx(np.trapezoid(disp, t) / 20.0, rel=1e-15)
    # the ensemble is what it was built to be: mean and spread follow mu(t) and sigma(t)
    # (standard error of the mean ~ 0.15 / sqrt(257) < 0.01)
    assert np.max(np.abs(s.mean - _mu(t))) < 0.06
    assert np.max(np.abs(s.std / (np.sqrt(1.25) * _sigma(t)) - 1.0)) < 0.3


def test_closed_form_sine():
    """y_k(t) = a_k sin t + c: mean, std, quantiles, dispersion and window means exactly."""
    a = np.array([1.0, 2.0, 3.0, 4.0])
    c = 5.0
    h = 0.5
    t = h * np.arange(13)  # 0 .. 6 s
    y = a[:, None] * np.sin(t)[None, :] + c
    s = ensemble_statistics(y, t, levels=(0.0, 1.0), window=(0.3, 2.2), block=3)
    sin = np.sin(t)
    np.testing.assert_allclose(s.mean, 2.5 * sin + c, rtol=1e-15)
    # ddof=1: sum (a - 2.5)^2 = 5, divided by n - 1 = 3
    np.testing.assert_allclose(s.std, math.sqrt(5.0 / 3.0) * np.abs(sin), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(s.quantiles[0.0], c + sin * np.where(sin > 0, 1.0, 4.0), rtol=1e-15)
    np.testing.assert_allclose(s.quantiles[1.0], c + sin * np.where(sin > 0, 4.0, 1.0), rtol=1e-15)
    d = math.sqrt(5.0 / 3.0) * np.abs(sin) / (2.5 * sin + c)
    np.testing.assert_allclose(s.dispersion, d, rtol=1e-14, atol=1e-15)
    assert s.dispersion[0] == 0.0  # all realisations equal c at t = 0
    # window (0.3, 2.2) holds the samples 0.5, 1.0, 1.5, 2.0 (indices 1..4): trapezoid by hand
    d1, d2, d3, d4 = (
        math.sqrt(5.0 / 3.0) * abs(math.sin(x)) / (2.5 * math.sin(x) + c)
        for x in (0.5, 1.0, 1.5, 2.0)
    )
    expected = h * (d1 / 2 + d2 + d3 + d4 / 2) / (2.0 - 0.5)
    assert s.window == (0.3, 2.2)
    assert s.mean_dispersion == pytest.approx(expected, rel=1e-14)
    assert s.max_dispersion == pytest.approx(max(d1, d2, d3, d4), rel=1e-14)
    # the maximum of |sin| / (2.5 sin + 5) over samples: at 1.5 s inside the window
    assert s.max_dispersion == pytest.approx(d3, rel=1e-14)


def test_zero_mean_dispersion_inf_or_nan():
    """|mean| == 0: inf where the std is positive, nan where it is zero too; propagated."""
    y = np.array([[1.0, 0.0, 1.0, 1.0], [-1.0, 0.0, 3.0, 3.0], [0.0, 0.0, 2.0, 2.0]])
    t = np.array([0.0, 1.0, 2.0, 3.0])
    s = ensemble_statistics(y, t)
    assert s.dispersion[0] == math.inf
    assert math.isnan(s.dispersion[1])
    np.testing.assert_allclose(s.dispersion[2:], [0.5, 0.5], rtol=1e-15)
    assert math.isnan(s.mean_dispersion) and math.isnan(s.max_dispersion)
    s = ensemble_statistics(y, t, window=(2.0, 3.0))
    assert s.mean_dispersion == pytest.approx(0.5, rel=1e-15)
    assert s.max_dispersion == pytest.approx(0.5, rel=1e-15)
    s = ensemble_statistics(y[:, [0, 2, 3]], t[[0, 2, 3]])
    assert s.mean_dispersion == math.inf and s.max_dispersion == math.inf


def test_sign_kept_as_stored():
    """Negative quantities (force-on-bit): stats keep the sign, dispersion uses |mean|."""
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 50)
    y = -(1e5 + 1e3 * rng.standard_normal((20, t.size)))
    s = ensemble_statistics(y, t, name="force_on_bit")
    assert np.all(s.mean < 0) and np.all(s.quantiles[0.025] < s.quantiles[0.975])
    np.testing.assert_allclose(s.dispersion, s.std / -s.mean, rtol=1e-15)


def test_done_mask_equals_selected_rows(ensemble):
    t, y = ensemble
    rng = np.random.default_rng(11)
    done = rng.random(N) < 0.6
    done[:2] = True
    s = ensemble_statistics(y, t, levels=(0.1, 0.9), window=(1.0, 19.0), done=done, block=1000)
    r = ensemble_statistics(y[done], t, levels=(0.1, 0.9), window=(1.0, 19.0), block=1000)
    assert s.n == r.n == int(done.sum())
    for f in ("mean", "std", "dispersion"):
        np.testing.assert_array_equal(getattr(s, f), getattr(r, f))
    for level in (0.1, 0.9):
        np.testing.assert_array_equal(s.quantiles[level], r.quantiles[level])
    assert s.mean_dispersion == r.mean_dispersion and s.max_dispersion == r.max_dispersion


def test_to_dict_from_dict_round_trip(ensemble):
    t, y = ensemble
    s = ensemble_statistics(y[:, :40], t[:40], name="bit_speed", window=(0.0, 0.1))
    s.dispersion[3] = math.inf  # non-finite values survive too
    s.dispersion[4] = math.nan
    d = json.loads(json.dumps(s.to_dict()))
    assert isinstance(d["mean"], list) and isinstance(d["quantiles"]["0.025"], list)
    r = EnsembleStatistics.from_dict(d)
    assert r.name == "bit_speed" and r.n == N and r.window == s.window
    for f in ("time", "mean", "std", "dispersion"):
        np.testing.assert_array_equal(getattr(r, f), getattr(s, f))
    assert r.levels == [0.025, 0.975]
    for level in s.levels:
        np.testing.assert_array_equal(r.quantiles[level], s.quantiles[level])
    assert r.mean_dispersion == s.mean_dispersion and r.max_dispersion == s.max_dispersion


# --------------------------------------------------------------------------------------------
# storage: zarr and bounded reads
# --------------------------------------------------------------------------------------------


def test_zarr_array_identical(ensemble, tmp_path):
    zarr = pytest.importorskip("zarr")
    t, y = ensemble
    z = zarr.open_array(
        str(tmp_path / "rop.zarr"), mode="w", shape=y.shape, chunks=(16, 512), dtype="f8"
    )
    z[:] = y
    done = np.ones(N, dtype=bool)
    done[::5] = False
    for mask in (None, done):
        s = ensemble_statistics(z, t, done=mask, block=1000)
        r = ensemble_statistics(y, t, done=mask, block=1000)
        for f in ("mean", "std", "dispersion"):
            np.testing.assert_array_equal(getattr(s, f), getattr(r, f))
        for level in r.levels:
            np.testing.assert_array_equal(s.quantiles[level], r.quantiles[level])
        assert s.mean_dispersion == r.mean_dispersion
    n1, c1 = convergence_curve([z, z], t, done=done, block=1000)
    n2, c2 = convergence_curve([y, y], t, done=done, block=1000)
    np.testing.assert_array_equal(n1, n2)
    np.testing.assert_array_equal(c1, c2)


@pytest.mark.parametrize("block", [1000, 7])
def test_reads_bounded_by_block(ensemble, block):
    t, y = ensemble
    done = np.ones(N, dtype=bool)
    done[100:] = False
    arr = CountingArray(y)
    s = ensemble_statistics(arr, t, done=done, block=block)
    r = ensemble_statistics(y, t, done=done, block=block)
    np.testing.assert_array_equal(s.mean, r.mean)
    b = CountingArray(y)
    convergence_curve([arr, b], t, block=block)
    for counter in (arr, b):
        sizes = [size for _, size in counter.reads]
        assert max(sizes) <= N * block
        # every read is a time block of all rows
        for key, _ in counter.reads:
            assert key[0] == slice(None) and key[1].stop - key[1].start <= block
    # the statistics read each time sample once, in consecutive blocks
    first = [key[1] for key, _ in arr.reads[: math.ceil(T / block)]]
    assert [(k.start, k.stop) for k in first] == [
        (a, min(a + block, T)) for a in range(0, T, block)
    ]


# --------------------------------------------------------------------------------------------
# convergence
# --------------------------------------------------------------------------------------------


def test_convergence_against_numpy(ensemble):
    t, y = ensemble
    y2 = 3.0 * np.cos(t) + 0.2 * np.random.default_rng(5).standard_normal((N, T))
    scales = (2.0, 0.5)
    n, conv = convergence_curve([y, y2], t, block=1000, scales=scales)
    integrand = (y / scales[0]) ** 2 + (y2 / scales[1]) ** 2
    per_run = np.trapezoid(integrand, t, axis=1)
    expected = np.sqrt(np.cumsum(per_run) / np.arange(1, N + 1))
    np.testing.assert_array_equal(n, np.arange(1, N + 1))
    # sums of T positive terms in another order: relative error far below T * eps ~ 1e-12
    np.testing.assert_allclose(conv, expected, rtol=1e-12)
    assert conv[0] == pytest.approx(math.sqrt(per_run[0]), rel=1e-13)
    # a mapping with a mapping of scales gives the same curve; scales divide each component
    _, conv_d = convergence_curve(
        {"rop": y, "bit_speed": y2}, t, block=7, scales={"bit_speed": 0.5, "rop": 2.0}
    )
    np.testing.assert_allclose(conv_d, expected, rtol=1e-12)
    _, conv_m = convergence_curve([y / 2.0, y2 / 0.5], t, block=1000)
    np.testing.assert_allclose(conv_m, conv, rtol=1e-14)


def test_convergence_first_value_and_done(ensemble):
    t, y = ensemble
    _, conv = convergence_curve([y], t)
    assert conv[0] == pytest.approx(math.sqrt(np.trapezoid(y[0] ** 2, t)), rel=1e-13)
    done = np.zeros(N, dtype=bool)
    done[[5, 17, 200]] = True
    n, conv = convergence_curve([y], t, done=done)
    np.testing.assert_array_equal(n, [1, 2, 3])
    per_run = np.trapezoid(y[[5, 17, 200]] ** 2, t, axis=1)
    np.testing.assert_allclose(conv, np.sqrt(np.cumsum(per_run) / [1, 2, 3]), rtol=1e-13)


def test_convergence_iid_converges():
    """I.i.d. realisations: the curve settles, towards sqrt(E int y^2 dt)."""
    rng = np.random.default_rng(42)
    n_runs = 800
    t = np.linspace(0.0, 2.0, 401)
    y = _mu(t) + _sigma(t) * rng.standard_normal((n_runs, t.size))
    n, conv = convergence_curve([y], t, block=100)
    assert np.ptp(conv[-200:]) < 0.2 * np.ptp(conv[:200])
    assert np.std(np.diff(conv[-200:])) < 0.1 * np.std(np.diff(conv[:200]))
    # E int y^2 dt = int (mu^2 + sigma^2) dt; the estimate is within 4 standard errors
    exact = np.trapezoid(_mu(t) ** 2 + _sigma(t) ** 2, t)
    per_run = np.trapezoid(y**2, t, axis=1)
    assert abs(conv[-1] ** 2 - exact) < 4.0 * per_run.std(ddof=1) / math.sqrt(n_runs)


# --------------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------------


def test_error_time_length(ensemble):
    t, y = ensemble
    with pytest.raises(ValueError, match=re.escape("time: got 5002 samples, expected 5003")):
        ensemble_statistics(y, t[:-1])
    with pytest.raises(ValueError, match=re.escape("time: got 5002 samples, expected 5003")):
        convergence_curve([y], t[:-1])
    with pytest.raises(ValueError, match=re.escape("y: got shape (5003,), expected a 2-D")):
        ensemble_statistics(y[0], t)
    with pytest.raises(ValueError, match=re.escape("ys[1]: got shape (257, 5002), expected")):
        convergence_curve([y, y[:, 1:]], t)


@pytest.mark.parametrize("levels", [(0.025, 1.5), (-0.1,), (0.5, float("nan")), ("low", "high")])
def test_error_levels(ensemble, levels):
    t, y = ensemble
    msg = f"levels: got {levels!r}, expected values in [0, 1]"
    with pytest.raises(ValueError, match=re.escape(msg)):
        ensemble_statistics(y, t, levels=levels)


@pytest.mark.parametrize("window", [(5.0, 2.0), (-1.0, 3.0), (0.0, 21.0), (4.0, 4.0)])
def test_error_window(ensemble, window):
    t, y = ensemble
    msg = (
        f"window: got ({window[0]}, {window[1]}), expected t_a < t_b inside [t0, tT] = [0.0, 20.0]"
    )
    with pytest.raises(ValueError, match=re.escape(msg)):
        ensemble_statistics(y, t, window=window)


def test_error_window_without_two_samples():
    t = np.array([0.0, 1.0, 2.0])
    y = np.ones((3, 3))
    with pytest.raises(ValueError, match=re.escape("window: got (0.2, 0.8) holding 0 time")):
        ensemble_statistics(y, t, window=(0.2, 0.8))


def test_error_fewer_than_two_rows(ensemble):
    t, y = ensemble
    with pytest.raises(ValueError, match=re.escape("y: got 1 realisation(s), expected at least 2")):
        ensemble_statistics(y[:1], t)
    done = np.zeros(N, dtype=bool)
    done[3] = True
    msg = "done: got 1 realisation(s) selected, expected at least 2"
    with pytest.raises(ValueError, match=re.escape(msg)):
        ensemble_statistics(y, t, done=done)
    with pytest.raises(ValueError, match=re.escape("done: got shape (256,), expected (257,)")):
        ensemble_statistics(y, t, done=done[1:])
    with pytest.raises(ValueError, match=re.escape("done: got dtype int64, expected a boolean")):
        ensemble_statistics(y, t, done=done.astype(np.int64))
    with pytest.raises(ValueError, match=re.escape("done: got 0 realisation(s) selected")):
        convergence_curve([y], t, done=np.zeros(N, dtype=bool))
    with pytest.raises(ValueError, match=re.escape("block: got 0, expected a positive integer")):
        ensemble_statistics(y, t, block=0)


# --------------------------------------------------------------------------------------------
# plots
# --------------------------------------------------------------------------------------------


def _is_png(path):
    data = path.read_bytes()
    return len(data) > len(PNG_SIGNATURE) and data[:8] == PNG_SIGNATURE


def test_display_defaults():
    assert DISPLAY_UNITS["rop"] == (3600.0, "m/h")
    assert DISPLAY_UNITS["bit_speed"][0] == pytest.approx(9.549296585513721, rel=1e-15)
    assert DISPLAY_UNITS["force_on_bit"] == (-1e-3, "kN")
    assert set(LABELS) == set(DISPLAY_UNITS)


def test_plot_envelope_band_covers_quantiles(ensemble, tmp_path):
    from matplotlib.collections import PolyCollection

    t, y = ensemble
    m = 300
    t, y = t[:m], -(1e5 + 1e4 * y[:, :m])  # a force-on-bit: stored negative
    s = ensemble_statistics(y, t, name="force_on_bit", block=128)
    path = tmp_path / "fob.png"
    fig = plot_envelope(s, path=path, samples=y[:3])
    assert _is_png(path)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "force-on-bit (kN)"
    polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(polys) == 1
    verts = np.concatenate([p.vertices for p in polys[0].get_paths()])
    idx = np.searchsorted(t, verts[:, 0])
    np.testing.assert_array_equal(t[idx], verts[:, 0])
    lo, hi = -1e-3 * s.quantiles[0.025], -1e-3 * s.quantiles[0.975]
    assert np.all(lo > hi) and np.all(hi > 0)  # displayed as positive kN, order flipped
    top = np.full(m, -np.inf)
    bottom = np.full(m, np.inf)
    np.maximum.at(top, idx, verts[:, 1])
    np.minimum.at(bottom, idx, verts[:, 1])
    np.testing.assert_array_equal(top, lo)
    np.testing.assert_array_equal(bottom, hi)
    # the mean line and the sample paths, scaled
    lines = ax.get_lines()
    np.testing.assert_array_equal(lines[-1].get_ydata(), -1e-3 * s.mean)
    np.testing.assert_array_equal(lines[0].get_ydata(), -1e-3 * y[0])

    # explicit units on given axes (ROP in m/h)
    from matplotlib.figure import Figure

    r = ensemble_statistics(1e-3 * y, t, name="rop")
    fig2 = Figure()
    ax2 = fig2.add_subplot()
    assert plot_envelope(r, ax=ax2, unit_scale=2.0, unit="u", label="x") is fig2
    assert ax2.get_ylabel() == "x (u)"
    v = np.concatenate([p.vertices for p in ax2.collections[0].get_paths()])
    assert v[:, 1].max() == 2.0 * r.quantiles[0.975].max()


def test_plot_dispersion_and_convergence(ensemble, tmp_path):
    t, y = ensemble
    stats = [
        ensemble_statistics(y, t, name="rop", block=1000),
        ensemble_statistics(2.0 + y**2, t, name="bit_speed", block=1000),
    ]
    path = tmp_path / "dispersion.png"
    fig = plot_dispersion(stats, path=path)
    assert _is_png(path)
    lines = fig.axes[0].get_lines()
    assert len(lines) == 2
    for line, s in zip(lines, stats, strict=True):
        np.testing.assert_array_equal(line.get_ydata(), 100.0 * s.dispersion)
        assert line.get_label().startswith(LABELS[s.name])
    n, conv = convergence_curve([y], t)
    path = tmp_path / "convergence.png"
    fig = plot_convergence(n, conv, path=path)
    assert _is_png(path)
    np.testing.assert_array_equal(fig.axes[0].get_lines()[0].get_ydata(), conv)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["convergence.png", "dispersion.png"]


def test_plots_without_a_path_write_nothing(ensemble, tmp_path, monkeypatch):
    """No ``path``: the figure is returned, complete, and nothing is saved, anywhere (not in the
    working directory, not by any other savefig call)."""
    from matplotlib.figure import Figure

    saved = []
    real_savefig = Figure.savefig

    def spy(fig, fname, *args, **kwargs):
        saved.append(fname)
        return real_savefig(fig, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    monkeypatch.chdir(tmp_path)
    t, y = ensemble
    t, y = t[:300], y[:, :300]
    s = ensemble_statistics(y, t, name="rop")
    n, conv = convergence_curve([y], t)
    figures = [plot_envelope(s), plot_dispersion([s]), plot_convergence(n, conv)]
    assert saved == [] and list(tmp_path.iterdir()) == []
    np.testing.assert_array_equal(figures[0].axes[0].get_lines()[-1].get_ydata(), 3600.0 * s.mean)
    np.testing.assert_array_equal(figures[1].axes[0].get_lines()[0].get_ydata(), 100 * s.dispersion)
    np.testing.assert_array_equal(figures[2].axes[0].get_lines()[0].get_ydata(), conv)
    # what the caller saves is a whole figure
    for name, fig in zip(("envelope", "dispersion", "convergence"), figures, strict=True):
        fig.savefig(tmp_path / f"{name}.png")
        assert _is_png(tmp_path / f"{name}.png")
    assert len(saved) == 3
