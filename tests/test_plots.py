"""Tests of hrlfd.plots on small fabricated run directories."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from matplotlib.figure import Figure
from matplotlib.image import imread

from hrlfd import plots
from hrlfd.plots import (
    group_runs,
    interval_note,
    iqm,
    iqm_interval,
    plot_curve_groups,
    plot_heatmaps,
    plot_learning_curves,
    plot_paths,
    plot_runs,
    plot_single_curve,
    read_metrics,
    read_metrics_csv,
    run_label,
)

FRAMES = np.array([0.0, 1000.0, 2000.0, 3000.0])
HEADER = ["frames", "wall_s", "eval_reward", "eval_success", "loss"]


def _write_run(
    root: Path,
    name: str,
    *,
    algo: str,
    seed: int,
    demo: str | None,
    rows: list[list[object]] | None = None,
    recipe: str = "maze",
    header: list[str] = HEADER,
) -> Path:
    d = root / name
    d.mkdir(parents=True)
    demo_yaml = "null" if demo is None else demo
    (d / "config.yaml").write_text(
        f"recipe: {recipe}\nalgo: {algo}\nseed: {seed}\ndemo: {demo_yaml}\nextra:\n  lr: 0.001\n"
    )
    if rows is None:  # eval_reward = frames / 1000 + seed, eval_success = seed / 2
        rows = [[f, f / 10, f / 1000 + seed, seed / 2, ""] for f in FRAMES]
    lines = [",".join(header)] + [",".join(str(c) for c in r) for r in rows]
    (d / "metrics.csv").write_text("\n".join(lines) + "\n")
    return d


@pytest.fixture
def runs(tmp_path: Path) -> list[Path]:
    """3 seeds of rbrs with a demo and 3 seeds of hrl0 without (hrl0 rewards shifted by −1)."""
    dirs = []
    for s in range(3):
        dirs.append(_write_run(tmp_path, f"rbrs_s{s}", algo="rbrs", seed=s, demo="maze_q4"))
        rows = [[f, f / 10, f / 1000 + s - 1, 0.0, 0.5] for f in FRAMES]
        dirs.append(_write_run(tmp_path, f"hrl0_s{s}", algo="hrl0", seed=s, demo=None, rows=rows))
    return dirs


def _add_maze_files(d: Path, *, demo: bool = True, n_eps: int = 5) -> None:
    counts = torch.zeros(3, 13, 17)
    counts[0, 11, 1] = 50.0
    counts[1, 10:12, 1:8] = 20.0
    counts[2, 4:12, 1:5] = 100.0
    torch.save({"fractions": [0.0, 0.5, 1.0], "counts": counts}, d / "visits.pt")
    t = 12
    path = torch.tensor([[11.0, c] for c in range(1, 1 + t)])  # along the bottom corridor
    paths = path.expand(n_eps, t, 2).clone()
    mask = torch.ones(n_eps, t, dtype=torch.bool)
    mask[0, 6:] = False
    torch.save({"paths": paths, "mask": mask}, d / "eval_paths.pt")
    if demo:
        states = torch.tensor([[11.0, 1.0], [11.0, 2.0], [10.0, 2.0], [10.0, 3.0]])
        torch.save({"states": states, "actions": torch.zeros(3, dtype=torch.int64)}, d / "demo.pt")


def _assert_png(path: Path | None, min_bytes: int = 5000) -> None:
    assert path is not None
    path = Path(path)
    assert path.is_file()
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > min_bytes
    img = imread(path)
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert img[..., :3].std() > 0.01  # not a blank canvas


@pytest.fixture
def captured(monkeypatch: pytest.MonkeyPatch) -> list:
    """The figures the plotting functions save, for inspection."""
    figs: list = []
    real_savefig = Figure.savefig

    def savefig(fig, *args, **kwargs):
        figs.append(fig)
        return real_savefig(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return figs


# ---------------------------------------------------------------------------------------------- statistics
def _ragged_curves(
    rng: np.random.Generator, n_runs: int, n_points: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Runs with different frame ranges and values in [0, 1], so that the seeds per grid point vary."""
    curves = []
    for _ in range(n_runs):
        lo, hi = sorted(rng.integers(0, n_points, size=2))
        frames = np.arange(lo, hi + 1) * 100.0
        curves.append((frames, rng.random(frames.size) ** 3))
    return curves


def test_public_api() -> None:
    from hrlfd.plots import mark_start_goal, maze_start_goal, save_figure, style_maze_axes

    assert {"mark_start_goal", "maze_start_goal", "save_figure", "style_maze_axes"} <= set(plots.__all__)
    assert all(callable(f) for f in (mark_start_goal, maze_start_goal, save_figure, style_maze_axes))
    assert all(hasattr(plots, name) for name in plots.__all__)
    assert not hasattr(plots, "mean_ci") and not hasattr(plots, "t_quantile")


def test_iqm_is_rliables_interquartile_mean_per_grid_point() -> None:
    from rliable import metrics

    x = np.random.default_rng(0).standard_normal((11, 6))
    x[0] = 100.0  # an outlier run, trimmed away
    np.testing.assert_allclose(iqm(x), [metrics.aggregate_iqm(x[:, j]) for j in range(6)], rtol=1e-12)
    assert np.all(np.abs(iqm(x)) < 2.0)
    for n in (1, 2, 3):  # n < 4: nothing trimmed
        np.testing.assert_allclose(iqm(x[1 : 1 + n]), x[1 : 1 + n].mean(0), rtol=1e-12)
    np.testing.assert_allclose(iqm(np.array([[0.0], [1.0], [5.0], [9.0]])), [3.0])  # middle two of four


def test_iqm_interval_known_numbers() -> None:
    grid = np.array([0.0, 1.0])
    curves = [(np.array([0.0, 1.0]), np.array([v, v])) for v in range(10)]
    center, lo, hi = iqm_interval(curves, grid)
    np.testing.assert_allclose(center, [4.5, 4.5])  # mean of 2..7
    assert np.all((lo > 0.0) & (lo < 4.5) & (hi > 4.5) & (hi < 9.0))
    # the batched bootstrap agrees with rliable's own, one resample at a time
    from rliable import library as rly

    np.random.seed(1)
    ref = rly.StratifiedBootstrap(np.arange(10.0)[:, None]).conf_int(iqm, reps=2000, method="percentile")
    np.testing.assert_allclose([lo[0], hi[0]], ref[:, 0], atol=0.3)
    three = [(np.array([0.0, 1.0]), np.array([v, v])) for v in (1.0, 2.0, 3.0)]
    center, lo, hi = iqm_interval(three, grid)
    np.testing.assert_allclose(center, [2.0, 2.0])
    assert np.all((lo >= 1.0) & (lo < 2.0) & (hi > 2.0) & (hi <= 3.0))


def test_iqm_interval_stays_within_the_seeds_range() -> None:
    """At every grid point: min ≤ lo ≤ IQM ≤ hi ≤ max of the seeds' values there; one seed: lo = hi."""
    rng = np.random.default_rng(3)
    for n_runs in (2, 3, 5, 10):
        curves = _ragged_curves(rng, n_runs, 40)
        grid = np.arange(-2, 42) * 100.0
        center, lo, hi = iqm_interval(curves, grid, reps=500)
        ys = np.stack([plots.intervals.interp_curve(f, v, grid) for f, v in curves])
        n = np.isfinite(ys).sum(0)
        some = n > 0
        assert np.all(np.isnan(center[~some]) & np.isnan(lo[~some]) & np.isnan(hi[~some]))
        ymin, ymax = np.nanmin(ys[:, some], 0), np.nanmax(ys[:, some], 0)
        eps = 1e-12
        assert np.all(ymin - eps <= lo[some]) and np.all(hi[some] <= ymax + eps)
        assert np.all(lo[some] <= center[some] + eps) and np.all(center[some] <= hi[some] + eps)
        one = n == 1
        np.testing.assert_array_equal(lo[one], center[one])
        np.testing.assert_array_equal(hi[one], center[one])
        np.testing.assert_allclose(center[one], np.nanmax(ys[:, one], 0))


def test_iqm_interval_of_a_rare_success_stays_in_zero_one() -> None:
    """One seed of five succeeds: mean ± t·s/√n would reach below 0 and above 1, the bootstrap does not."""
    frames = np.array([0.0, 1.0])
    curves = [(frames, np.full(2, v)) for v in (0.0, 0.0, 0.0, 0.0, 1.0)]
    _, lo, hi = iqm_interval(curves, frames)
    np.testing.assert_array_equal(lo, [0.0, 0.0])
    assert np.all((hi > 0.0) & (hi <= 1.0))


def test_iqm_interval_is_reproducible_and_leaves_numpy_global_state() -> None:
    curves = _ragged_curves(np.random.default_rng(5), 10, 100)
    grid = np.arange(100) * 100.0
    np.random.seed(123)
    state = np.random.get_state()[1].copy()
    first = iqm_interval(curves, grid)
    assert np.array_equal(np.random.get_state()[1], state)
    again = iqm_interval(curves, grid)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    other = iqm_interval(curves, grid, seed=1)
    np.testing.assert_array_equal(other[0], first[0])  # the IQM itself does not depend on the seed
    assert not np.array_equal(np.nan_to_num(other[1]), np.nan_to_num(first[1]))


def test_iqm_interval_interpolates_only_within_each_run() -> None:
    a = (np.array([0.0, 100.0]), np.array([0.0, 10.0]))
    b = (np.array([50.0, 0.0]), np.array([10.0, 0.0]))  # unsorted, shorter range
    grid = np.array([-10.0, 0.0, 25.0, 50.0, 75.0, 100.0, 150.0])
    center, lo, hi = iqm_interval([a, b], grid)
    assert np.isnan(center[0]) and np.isnan(center[-1])
    assert np.isnan(lo[0]) and np.isnan(hi[-1])
    assert center[2] == pytest.approx(3.75)  # at 25: a = 2.5, b = 5
    assert 2.5 <= lo[2] < 3.75 < hi[2] <= 5.0
    # at 75 and 100 only run a covers the grid: its value, zero width
    np.testing.assert_allclose(center[4:6], [7.5, 10.0])
    np.testing.assert_array_equal(lo[4:6], center[4:6])
    np.testing.assert_array_equal(hi[4:6], center[4:6])


def test_iqm_interval_drops_nan_points_and_rejects_bad_input() -> None:
    f = np.array([0.0, 1.0, 2.0])
    center, _, _ = iqm_interval([(f, np.array([0.0, np.nan, 4.0]))], np.array([1.0]))
    assert center[0] == pytest.approx(2.0)  # interpolated across the missing value
    center, _, _ = iqm_interval([(f, np.full(3, np.nan))], np.array([1.0]))
    assert np.isnan(center[0])
    with pytest.raises(ValueError, match="iqm_interval needs at least one curve"):
        iqm_interval([], np.array([1.0]))
    with pytest.raises(ValueError, match=r"frames and values differ in length: \(3,\) vs \(2,\)"):
        iqm_interval([(f, np.zeros(2))], np.array([1.0]))
    with pytest.raises(ValueError, match=r"grid must be 1-D, got shape \(2, 2\)"):
        iqm_interval([(f, f)], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="need reps ≥ 1 and 0 < confidence < 1, got reps=0"):
        iqm_interval([(f, f)], f, reps=0)


# -------------------------------------------------------------------------------------------------------- io
def test_read_metrics_floats_and_nan(tmp_path: Path) -> None:
    d = _write_run(
        tmp_path, "r", algo="rbrs", seed=0, demo=None, rows=[[0, 1.5, "", 0, ""], [100, 3, 2.5, 1, 7]]
    )
    m = read_metrics(d)
    assert list(m) == HEADER
    assert all(v.dtype == np.float64 and v.shape == (2,) for v in m.values())
    np.testing.assert_array_equal(m["frames"], [0.0, 100.0])
    assert np.isnan(m["eval_reward"][0]) and m["eval_reward"][1] == 2.5
    assert np.isnan(m["loss"][0]) and m["loss"][1] == 7.0
    empty = _write_run(tmp_path, "e", algo="rbrs", seed=0, demo=None, rows=[])
    m = read_metrics(empty)
    assert list(m) == HEADER and all(v.size == 0 for v in m.values())
    with pytest.raises(FileNotFoundError, match=r"missing/metrics\.csv"):
        read_metrics(tmp_path / "missing")


def test_read_metrics_csv_reads_a_renamed_copy(tmp_path: Path) -> None:
    d = _write_run(tmp_path, "r", algo="rbrs", seed=1, demo=None)
    copy = tmp_path / "mc5_rbrs-s1.csv"
    copy.write_text((d / "metrics.csv").read_text())
    from_file, from_dir = read_metrics_csv(copy), read_metrics(d)
    assert list(from_file) == list(from_dir) == HEADER
    for name in HEADER:
        np.testing.assert_array_equal(from_file[name], from_dir[name])
    with pytest.raises(FileNotFoundError, match=r"missing\.csv"):
        read_metrics_csv(tmp_path / "missing.csv")


def test_group_runs_labels_and_seed_counts(runs: list[Path], tmp_path: Path) -> None:
    groups = group_runs(runs)
    assert list(groups) == ["hrl0", "rbrs (maze_q4)"]
    assert [len(v) for v in groups.values()] == [3, 3]
    assert groups["rbrs (maze_q4)"] == [tmp_path / f"rbrs_s{s}" for s in range(3)]
    other = _write_run(tmp_path, "hrac_s0", algo="hrac", seed=0, demo="demos/maze_q4.pt", recipe="ant")
    groups = group_runs([*runs, other])
    assert set(groups) == {"maze/hrl0", "maze/rbrs (maze_q4)", "ant/hrac (maze_q4)"}
    by_seed = group_runs(runs, by=["seed"])
    assert list(by_seed) == [f"hrl0 seed={s}" for s in range(3)] + [
        f"rbrs (maze_q4) seed={s}" for s in range(3)
    ]
    assert all(len(v) == 1 for v in by_seed.values())
    assert list(group_runs(runs, by=["m"])) == ["hrl0 m=?", "rbrs (maze_q4) m=?"]  # a key no run has
    noisy = _write_run(tmp_path, "noisy", algo="hrac", seed=0, demo=None)
    with open(noisy / "config.yaml", "a") as f:
        f.write("man_noise: 0.005000000000000001\n")  # 0.1 · 0.05 as the config saved it
    assert run_label(noisy, by=["man_noise", "seed"]) == "hrac man_noise=0.005 seed=0"


# --------------------------------------------------------------------------------------------------- figures
def test_learning_curves_figure(runs: list[Path], tmp_path: Path, captured: list) -> None:
    out = plot_learning_curves(runs, tmp_path / "out" / "curves.png", threshold=5.5)
    _assert_png(out)
    (fig,) = captured
    ax = fig.axes[0]
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts == ["hrl0 (n=3)", "rbrs (maze_q4) (n=3)", "threshold 5.5"]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    np.testing.assert_allclose(lines["rbrs (maze_q4) (n=3)"].get_xdata(), FRAMES)
    np.testing.assert_allclose(lines["rbrs (maze_q4) (n=3)"].get_ydata(), FRAMES / 1000 + 1)  # seeds 0, 1, 2
    np.testing.assert_allclose(lines["hrl0 (n=3)"].get_ydata(), FRAMES / 1000)
    np.testing.assert_allclose(lines["threshold 5.5"].get_ydata(), [5.5, 5.5])
    assert len(ax.collections) == 2  # one shaded band per group
    band = ax.collections[1].get_paths()[0].vertices[:, 1]
    # rbrs's seeds give frames / 1000 + {0, 1, 2}: the band stays within them
    assert band.min() >= 0.0 and band.max() <= FRAMES[-1] / 1000 + 2
    curves = [(FRAMES, FRAMES / 1000 + s) for s in range(3)]
    _, lo, hi = iqm_interval(curves, FRAMES)
    np.testing.assert_allclose(np.unique(band), np.unique(np.r_[lo, hi]))  # the band is [lo, hi]
    assert "eval_reward" in ax.get_title()
    assert interval_note() == "IQM, 95% stratified-bootstrap CI (rliable)"
    assert ax.get_title().endswith(interval_note())


def test_learning_curves_rare_success_band_in_zero_one(tmp_path: Path, captured: list) -> None:
    rows = [[f, 0, 1.0, 0.0, ""] for f in FRAMES]
    runs = [_write_run(tmp_path, f"r{s}", algo="rbrs", seed=s, demo=None, rows=rows) for s in range(4)]
    hit = [[f, 0, 1.0, float(f >= 2000), ""] for f in FRAMES]
    runs.append(_write_run(tmp_path, "r4", algo="rbrs", seed=4, demo=None, rows=hit))
    plot_learning_curves(runs, tmp_path / "success.png", metric="eval_success")
    ax = captured[-1].axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["rbrs (n=5)"]
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() == 0.0 and 0.0 < band.max() <= 1.0


def test_learning_curves_one_seed_has_no_band(runs: list[Path], tmp_path: Path, captured: list) -> None:
    plot_learning_curves(runs[:1], tmp_path / "one.png")
    ax = captured[-1].axes[0]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["rbrs (maze_q4) (n=1)"]
    assert not ax.collections
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), FRAMES / 1000)
    assert "no interval" in ax.get_title() and "CI" not in ax.get_title()


def test_learning_curves_figure_is_reproducible(runs: list[Path], tmp_path: Path, captured: list) -> None:
    plot_learning_curves(runs, tmp_path / "a.png", metric="eval_success")
    plot_learning_curves(runs, tmp_path / "b.png", metric="eval_success")
    first, second = (fig.axes[0].collections for fig in captured)
    assert len(first) == len(second) == 2
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a.get_paths()[0].vertices, b.get_paths()[0].vertices)


def test_learning_curves_missing_metric_raises(runs: list[Path], tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no_such_metric"):
        plot_learning_curves(runs, tmp_path / "x.png", metric="no_such_metric")
    assert not (tmp_path / "x.png").exists()


def test_curve_groups_legend_band_and_title(tmp_path: Path, captured: list) -> None:
    """Curves given directly: n per group in the legend, the band inside the seeds' range, groups in order."""
    rng = np.random.default_rng(7)
    frames = np.arange(20) * 100.0
    success = [(frames, (rng.random(20) < 0.2).astype(float)) for _ in range(5)]  # rare successes in {0, 1}
    one = [(frames, np.linspace(0.0, 1.0, 20))]
    with_nan = (np.r_[frames, np.nan], np.r_[np.full(20, 0.5), 1.0])  # the non-finite point is dropped
    groups = {
        "z rare": success,
        "a one seed": one,
        "empty": [],
        "nan": [with_nan, (frames, np.full(20, np.nan))],
    }
    out = plot_curve_groups(groups, tmp_path / "g.png", metric="eval_success", threshold=0.8, title="door")
    _assert_png(out)
    ax = captured[-1].axes[0]
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts == ["z rare (n=5)", "a one seed (n=1)", "nan (n=1)", "threshold 0.8"]  # given order kept
    assert [ln.get_color() for ln in ax.get_lines()[:3]] == ["C0", "C1", "C3"]  # "empty" keeps its slot
    assert ax.get_title() == f"door\n{interval_note()}" and ax.get_ylabel() == "eval_success"
    (band,) = ax.collections  # only the group of 5 has a band
    y = band.get_paths()[0].vertices[:, 1]
    assert y.min() >= 0.0 and y.max() <= 1.0
    _, lo, hi = iqm_interval(success, frames)
    np.testing.assert_allclose(np.unique(y), np.unique(np.r_[lo, hi]))
    np.testing.assert_allclose(ax.get_lines()[2].get_ydata(), np.full(20, 0.5))


def test_curve_groups_default_title_one_seed_and_errors(tmp_path: Path, captured: list) -> None:
    f = np.array([0.0, 1.0, 2.0])
    plot_curve_groups({"only": [(f, f + 1.0)]}, tmp_path / "a.png", log_y=True)
    ax = captured[-1].axes[0]
    assert ax.get_title() == "eval_reward vs frames\none seed per group: no interval"
    assert not ax.collections and ax.get_yscale() == "log"
    with pytest.raises(ValueError, match="no group"):
        plot_curve_groups({"a": [], "b": [(f, np.full(3, np.nan))]}, tmp_path / "b.png")
    with pytest.raises(ValueError, match="differ in length"):
        plot_curve_groups({"a": [(f, f[:2])]}, tmp_path / "c.png")
    assert not (tmp_path / "b.png").exists() and not (tmp_path / "c.png").exists()


def test_curves_from_csv_script(runs: list[Path], tmp_path: Path, captured: list, capsys) -> None:
    """benchmarks/curves_from_csv.py on renamed copies draws what plot_learning_curves draws from the runs."""
    import importlib.util

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "curves_from_csv.py"
    spec = importlib.util.spec_from_file_location("curves_from_csv", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    rows = tmp_path / "rows"
    rows.mkdir()
    for d in runs:
        (rows / f"mc5_{d.name}.csv").write_text((d / "metrics.csv").read_text())
    groups = ["--group", f"hrl0={rows}/mc5_hrl0_s*.csv", "--group", f"rbrs (maze_q4)={rows}/mc5_rbrs_s?.csv"]
    title = ["--title", "eval_reward vs frames (maze)"]
    out = script.main(["--out", str(tmp_path / "csv.png"), "--threshold", "5.5", *title, *groups])
    _assert_png(out)
    plot_learning_curves(runs, tmp_path / "dirs.png", threshold=5.5)
    from_csv, from_dirs = (fig.axes[0] for fig in captured)
    assert from_csv.get_title() == from_dirs.get_title()
    texts = [t.get_text() for t in from_csv.get_legend().get_texts()]
    assert texts == [t.get_text() for t in from_dirs.get_legend().get_texts()]
    for a, b in zip(from_csv.collections, from_dirs.collections, strict=True):
        np.testing.assert_array_equal(a.get_paths()[0].vertices, b.get_paths()[0].vertices)
    capsys.readouterr()
    with pytest.raises(SystemExit) as stop:
        script.main(["--out", str(tmp_path / "x.png"), "--group", f"none={rows}/nothing*.csv"])
    assert (
        stop.value.code == 2
        and f"--group none={rows}/nothing*.csv: no file matches" in capsys.readouterr().err
    )
    with pytest.raises(ValueError, match="no_such_metric"):
        script.main(
            ["--out", str(tmp_path / "x.png"), "--metric", "no_such_metric", "--group", f"a={rows}/*.csv"]
        )
    assert not (tmp_path / "x.png").exists()


def test_single_curve(tmp_path: Path) -> None:
    d = _write_run(tmp_path, "r", algo="rbrs", seed=3, demo="maze_q4")
    out = plot_single_curve(d)
    assert out == d / "curve.png"
    _assert_png(out)
    one = _write_run(tmp_path, "one", algo="rbrs", seed=0, demo=None, rows=[[500, 1.0, 2.0, 0.0, ""]])
    _assert_png(plot_single_curve(one), min_bytes=3000)


def test_single_curve_zero_rows_raises(tmp_path: Path) -> None:
    d = _write_run(tmp_path, "r", algo="rbrs", seed=0, demo=None, rows=[])
    with pytest.raises(ValueError, match="no rows"):
        plot_single_curve(d)
    assert not (d / "curve.png").exists()
    nan_only = _write_run(tmp_path, "n", algo="rbrs", seed=0, demo=None, rows=[[0, 1, "", "", ""]])
    with pytest.raises(ValueError, match="eval_reward"):
        plot_single_curve(nan_only)


def test_missing_optional_files_give_none(runs: list[Path], tmp_path: Path) -> None:
    assert plot_heatmaps(runs[0], tmp_path / "h.png") is None
    assert plot_paths(runs[0], tmp_path / "p.png") is None
    assert not (tmp_path / "h.png").exists() and not (tmp_path / "p.png").exists()


def test_heatmaps_and_paths(runs: list[Path], tmp_path: Path, captured: list) -> None:
    d = runs[0]
    _add_maze_files(d)
    _assert_png(plot_heatmaps(d, tmp_path / "h.png"))
    heat = captured[-1]
    assert [ax.get_title() for ax in heat.axes[:3]] == [
        "0% of training",
        "50% of training",
        "100% of training",
    ]
    img = heat.axes[2].get_images()[0].get_array()
    assert float(img.max()) == pytest.approx(math.log1p(100.0))
    _assert_png(plot_paths(d, tmp_path / "p.png"))
    ax = captured[-1].axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["agent (5 episodes)", "demonstration", "start", "goal"]
    segs = ax.collections[0].get_segments()
    assert [len(s) for s in segs] == [6, 12, 12, 12, 12]  # the mask cuts episode 0
    assert all(np.abs(s[:, 1] - 11.0).max() < 0.35 for s in segs)  # jittered around row 11 (y)
    assert not all(np.allclose(s, segs[1]) for s in segs[2:])  # episodes are jittered apart
    demo_line = next(ln for ln in ax.get_lines() if ln.get_label() == "demonstration")
    np.testing.assert_allclose(demo_line.get_xdata(), [1, 2, 2, 3])  # columns on x
    assert demo_line.get_linewidth() > 2 * ax.collections[0].get_linewidths()[0]


def test_continuous_paths_are_drawn_in_world_xy_over_the_arena(tmp_path: Path, captured: list) -> None:
    """Ant Maze: torso (x, y) over the U's blocks with the goal and its radius; the demo's (T, 30) states give
    their first two columns, one point per step. Meta-World: the hand from above, no arena."""
    from matplotlib.patches import Circle, Rectangle

    from hrlfd.envs.ant_model import maze_walls

    d = _write_run(tmp_path, "ant", algo="rbrs", seed=0, demo="ant_maze_q4", recipe="ant_maze")
    t = torch.linspace(0, 1, 40)[:, None]
    route = torch.cat([16 * t, 0 * t], -1)  # along the first corridor
    paths = torch.stack([route + 0.1 * k for k in range(3)])
    torch.save({"paths": paths, "mask": torch.ones(3, 40, dtype=torch.bool)}, d / "eval_paths.pt")
    states = torch.randn(25, 30)
    states[:, :2] = torch.stack([torch.full((25,), 16.0), torch.linspace(0, 16, 25)], -1)
    torch.save({"states": states}, d / "demo.pt")
    _assert_png(plot_paths(d, tmp_path / "ant.png"))
    ax = captured[-1].axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["agent (3 episodes)", "demonstration", "start", "goal", "success radius 5"]
    boxes = sorted((r.get_x(), r.get_y(), r.get_width()) for r in ax.patches if isinstance(r, Rectangle))
    assert boxes == sorted((w.pos[0] - 4, w.pos[1] - 4, 8.0) for w in maze_walls())
    circle = next(c for c in ax.patches if isinstance(c, Circle))
    assert tuple(circle.center) == (0.0, 16.0) and circle.radius == 5.0
    segs = ax.collections[0].get_segments()
    np.testing.assert_allclose(segs[2], paths[2].numpy(), rtol=1e-6)  # world coordinates, not jittered
    demo_line = next(ln for ln in ax.get_lines() if ln.get_label() == "demonstration")
    np.testing.assert_allclose(demo_line.get_xydata(), states[:, :2].numpy(), rtol=1e-6)
    start = next(ln for ln in ax.get_lines() if ln.get_label() == "start")
    np.testing.assert_allclose(start.get_xydata()[0], [0.1, 0.1], rtol=1e-5)  # the episodes' mean first point

    mw = _write_run(tmp_path, "mw", algo="rbrs", seed=0, demo="d.pt", recipe="drawer_open")
    hand = torch.tensor([[0.0, 0.6, 0.2], [0.05, 0.7, 0.15], [0.1, 0.75, 0.1]])
    torch.save({"paths": hand[None], "mask": torch.ones(1, 3, dtype=torch.bool)}, mw / "eval_paths.pt")
    _assert_png(plot_paths(mw, tmp_path / "mw.png"), min_bytes=2000)
    ax = captured[-1].axes[0]
    assert not ax.patches and ax.get_xlabel() == "hand x (m)"
    np.testing.assert_allclose(ax.collections[0].get_segments()[0], hand[:, :2].numpy(), rtol=1e-6)


def test_plot_runs_writes_all_figures(runs: list[Path], tmp_path: Path) -> None:
    _add_maze_files(runs[0])
    _add_maze_files(runs[1], demo=False)
    out_dir = tmp_path / "figs"
    written = plot_runs(runs, out_dir)
    names = sorted(p.name for p in written)
    assert names == sorted(
        ["curves.png", "success.png", "heatmaps_rbrs_s0.png", "paths_rbrs_s0.png", "heatmaps_hrl0_s0.png",
         "paths_hrl0_s0.png"]
    )  # fmt: skip
    for p in written:
        assert p.parent == out_dir
        _assert_png(p)


def test_plot_runs_skips_success_without_data(tmp_path: Path) -> None:
    header = ["frames", "wall_s", "eval_reward"]
    d = _write_run(
        tmp_path, "r", algo="hrac", seed=0, demo=None, header=header, rows=[[0, 1, 0.5], [10, 2, 1.5]]
    )
    with pytest.warns(UserWarning, match=r"success\.png"):
        written = plot_runs([d], tmp_path / "figs")
    assert [p.name for p in written] == ["curves.png"]


def test_plot_cli_by_splits_groups_per_config_key(runs: list[Path], tmp_path: Path, captured: list) -> None:
    from hrlfd.cli import main

    assert main(["plot", *map(str, runs), "--out", str(tmp_path / "figs"), "--by", "seed"]) == 0
    curves = captured[0].axes[0]
    texts = [t.get_text() for t in curves.get_legend().get_texts()]
    assert texts[:3] == [f"hrl0 seed={s} (n=1)" for s in range(3)]
    lines = {ln.get_label(): ln for ln in curves.get_lines()}
    np.testing.assert_allclose(lines["rbrs (maze_q4) seed=2 (n=1)"].get_ydata(), FRAMES / 1000 + 2)


def test_plot_cli_metric_figures_on_a_log_axis(tmp_path: Path, captured: list, capsys) -> None:
    from hrlfd.cli import main

    header = ["frames", "wall_s", "eval_reward", "critic_loss", "q"]
    rows = [[f, 0, 1, 10.0 ** (f / 1000), -(10.0 ** (f / 1000))] for f in FRAMES]
    runs = [
        _write_run(tmp_path, f"r{s}", algo="rbrs", seed=s, demo=None, rows=rows, header=header)
        for s in range(2)
    ]
    out = tmp_path / "figs"
    assert main(["plot", *map(str, runs), "--out", str(out), "--metric", "critic_loss", "q", "--logy"]) == 0
    assert (out / "critic_loss.png").is_file() and (out / "q.png").is_file()
    scales = {fig.axes[0].get_ylabel(): fig.axes[0].get_yscale() for fig in captured}
    assert scales == {"eval_reward": "linear", "critic_loss": "log", "q": "symlog"}  # Q ≤ 0: symmetric log
    line = captured[1].axes[0].get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), 10.0 ** (FRAMES / 1000))
    capsys.readouterr()
    assert main(["plot", *map(str, runs), "--out", str(out), "--metric", "no_such_metric"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hrlfd: error:") and "no_such_metric" in err and "\n" not in err
