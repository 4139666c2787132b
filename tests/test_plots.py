"""Tests of hrlfd.plots on small fabricated run directories."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from matplotlib.image import imread

from hrlfd import plots
from hrlfd.plots import (
    group_runs,
    mean_ci,
    plot_heatmaps,
    plot_learning_curves,
    plot_paths,
    plot_runs,
    plot_single_curve,
    read_metrics,
    run_label,
    t_quantile,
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
    real_save = plots._save

    def save(fig, out_path):
        figs.append(fig)
        return real_save(fig, out_path)

    monkeypatch.setattr(plots, "_save", save)
    return figs


# ---------------------------------------------------------------------------------------------- statistics
def test_t_quantile_table_and_expansion() -> None:
    assert t_quantile(1) == pytest.approx(12.706205, abs=1e-6)
    assert t_quantile(2) == pytest.approx(4.302653, abs=1e-6)
    assert t_quantile(30) == pytest.approx(2.042272, abs=1e-6)
    assert t_quantile(31) == pytest.approx(2.039513, abs=1e-5)
    assert t_quantile(100) == pytest.approx(1.983972, abs=1e-5)
    assert t_quantile(10**6) == pytest.approx(1.959964, abs=1e-5)
    with pytest.raises(ValueError):
        t_quantile(0)


def test_mean_ci_known_numbers() -> None:
    grid = np.array([0.0, 1.0])
    curves = [(np.array([0.0, 1.0]), np.array([v, v])) for v in (1.0, 2.0, 3.0)]
    mean, lo, hi = mean_ci(curves, grid)
    half = 4.302653 * 1.0 / math.sqrt(3)  # s = 1, n = 3
    np.testing.assert_allclose(mean, [2.0, 2.0])
    np.testing.assert_allclose(lo, [2.0 - half, 2.0 - half], atol=1e-6)
    np.testing.assert_allclose(hi, [2.0 + half, 2.0 + half], atol=1e-6)


def test_mean_ci_single_seed_has_zero_width() -> None:
    grid = np.array([0.0, 5.0, 10.0])
    mean, lo, hi = mean_ci([(np.array([0.0, 10.0]), np.array([1.0, 3.0]))], grid)
    np.testing.assert_allclose(mean, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(lo, mean)
    np.testing.assert_array_equal(hi, mean)


def test_mean_ci_interpolates_only_within_each_run() -> None:
    a = (np.array([0.0, 100.0]), np.array([0.0, 10.0]))
    b = (np.array([50.0, 0.0]), np.array([10.0, 0.0]))  # unsorted, shorter range
    grid = np.array([-10.0, 0.0, 25.0, 50.0, 75.0, 100.0, 150.0])
    mean, lo, hi = mean_ci([a, b], grid)
    assert np.isnan(mean[0]) and np.isnan(mean[-1])
    assert np.isnan(lo[0]) and np.isnan(hi[-1])
    # at 25: a = 2.5, b = 5 → mean 3.75, s = 1.25·√2, t(1) = 12.706205
    assert mean[2] == pytest.approx(3.75)
    half = 12.706205 * (1.25 * math.sqrt(2)) / math.sqrt(2)
    assert hi[2] - mean[2] == pytest.approx(half, rel=1e-6)
    assert mean[2] - lo[2] == pytest.approx(half, rel=1e-6)
    # at 75 and 100 only run a covers the grid: its value, zero width
    np.testing.assert_allclose(mean[4:6], [7.5, 10.0])
    np.testing.assert_array_equal(lo[4:6], mean[4:6])
    np.testing.assert_array_equal(hi[4:6], mean[4:6])


def test_mean_ci_drops_nan_points_and_rejects_bad_input() -> None:
    f = np.array([0.0, 1.0, 2.0])
    mean, _, _ = mean_ci([(f, np.array([0.0, np.nan, 4.0]))], np.array([1.0]))
    assert mean[0] == pytest.approx(2.0)  # interpolated across the missing value
    mean, _, _ = mean_ci([(f, np.full(3, np.nan))], np.array([1.0]))
    assert np.isnan(mean[0])
    with pytest.raises(ValueError):
        mean_ci([], np.array([1.0]))
    with pytest.raises(ValueError):
        mean_ci([(f, np.zeros(2))], np.array([1.0]))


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
    with pytest.raises(FileNotFoundError):
        read_metrics(tmp_path / "missing")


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
    half = 4.302653 / math.sqrt(3)
    assert band.max() == pytest.approx(FRAMES[-1] / 1000 + 1 + half, abs=1e-5)
    assert band.min() == pytest.approx(1 - half, abs=1e-5)
    assert "eval_reward" in ax.get_title()


def test_learning_curves_missing_metric_raises(runs: list[Path], tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no_such_metric"):
        plot_learning_curves(runs, tmp_path / "x.png", metric="no_such_metric")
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
