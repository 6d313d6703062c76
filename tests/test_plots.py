"""Curve smoothing against plain loops; figures are written as valid PNGs, atomically."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from cashmarl.evaluation import plots

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def loop_rolling_mean(values, window):
    # pandas rolling(window, center=True, min_periods=1).mean(): window [i - w//2, i + (w-1)//2], NaN skipped.
    result = []
    for i in range(len(values)):
        inside = [values[k] for k in range(i - window // 2, i + (window - 1) // 2 + 1)
                  if 0 <= k < len(values) and not math.isnan(values[k])]
        result.append(sum(inside) / len(inside) if inside else math.nan)
    return result


@pytest.mark.parametrize("window", [1, 2, 3, 4, 7, 50])
def test_rolling_mean_equals_a_plain_loop(window):
    values = list(np.random.default_rng(window).normal(size=23))
    values[5] = math.nan
    values[6] = math.nan
    np.testing.assert_allclose(plots.rolling_mean(values, window), loop_rolling_mean(values, window), equal_nan=True)


def test_rolling_mean_even_window_matches_pandas_convention():
    # pandas: Series(range(10)**2).rolling(4, center=True, min_periods=1).mean()[2] == mean(0, 1, 4, 9) == 3.5
    squares = [float(k * k) for k in range(10)]
    assert plots.rolling_mean(squares, 4)[2] == 3.5
    assert plots.rolling_mean(squares, 2)[1] == 0.5


def loop_smooth(rows, window, downsample):
    by_time = {}
    for t, v in rows:
        by_time.setdefault(t, []).append(v)
    times = sorted(by_time)
    means = [sum(by_time[t]) / len(by_time[t]) for t in times]
    stds = [float(np.std(by_time[t], ddof=1)) if len(by_time[t]) > 1 else math.nan for t in times]
    means, stds = loop_rolling_mean(means, window), loop_rolling_mean(stds, window)
    keep = range(0, len(times), downsample)
    return [times[k] for k in keep], [means[k] for k in keep], [stds[k] for k in keep]


def test_smooth_and_downsample_equals_a_plain_loop():
    rng = np.random.default_rng(0)
    rows = [(float(t), float(rng.normal(t / 10, 1.0))) for seed in range(3) for t in range(0, 200, 10)]
    rows += [(205.0, 1.0)]  # a timestep only one seed logged: NaN std there
    rng.shuffle(rows)
    t, v = zip(*rows)
    got = plots.smooth_and_downsample(t, v, window=5, downsample=3)
    expected = loop_smooth(rows, 5, 3)
    for actual, wanted in zip(got, expected):
        np.testing.assert_allclose(actual, wanted, equal_nan=True)


def test_paper_colours_and_next_colours():
    colours = plots.architecture_colours(["RNN-IMP", "cash", "INDV", "rnn_exp", "CASH w/o LN", "RNN-ID"])
    assert colours == {"RNN-IMP": "C1", "cash": "C2", "rnn_exp": "C0", "CASH w/o LN": "C3", "INDV": "C4",
                       "RNN-ID": "C5"}
    assert plots.architecture_colours(["INDV", "CASH"]) == {"INDV": "C4", "CASH": "C2"}  # C0-C3 stay reserved


def tidy_rows():
    rng = np.random.default_rng(1)
    rows = []
    for architecture in ("CASH", "RNN-EXP", "RNN-IMP"):
        for seed in range(2):
            for t in range(0, 100, 5):
                for metric in ("returns", "success", "snd"):
                    rows.append({"architecture": architecture, "seed": seed, "timestep": t, "metric": metric,
                                 "value": float(rng.uniform())})
    return rows


def assert_png(path):
    assert path.is_file()
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 1000
    import matplotlib.image

    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    return image


def test_learning_curves_png(tmp_path):
    path = tmp_path / "curves.png"
    written = plots.plot_learning_curves(tidy_rows(), path, window=3, downsample=2, title="QMIX Firefighting")
    assert written == path
    image = assert_png(path)
    assert image.shape[1] > 2 * image.shape[0]  # three panels side by side
    assert sorted(os.listdir(tmp_path)) == ["curves.png"]  # no temporary file left behind


def test_learning_curves_from_a_tidy_csv_with_one_seed(tmp_path):
    csv_path = tmp_path / "log.csv"
    lines = ["architecture,seed,timestep,metric,value"]
    lines += [f"INDV,0,{t},returns,{t / 10}" for t in range(10)]
    csv_path.write_text("\n".join(lines) + "\n")
    rows = plots.read_tidy_csv(csv_path)
    assert rows[3]["timestep"] == 3.0 and rows[3]["value"] == 0.3
    assert_png(plots.plot_learning_curves(rows, tmp_path / "one_seed.png"))


def test_metric_ranges_by_name_and_last_component():
    assert plots.metric_range("eval_ood/success") == (0.0, 1.0) == plots.metric_range("success")
    assert plots.metric_range("eval_id/snd") == (0.0, math.inf)
    assert plots.metric_range("train/team_return") == (-math.inf, math.inf)


def test_bands_stay_inside_the_metrics_range(tmp_path, monkeypatch):
    # seeds at 0 and 0.9 on a success rate: mean 0.45 +- std 0.64 would leave [0, 1] on both sides
    per_seed = {"eval_ood/success": (0.0, 0.9), "train/team_return": (-3.0, 1.0)}
    rows = [{"architecture": "CASH", "seed": seed, "timestep": t, "metric": metric, "value": value}
            for t in range(4) for metric, values in per_seed.items() for seed, value in enumerate(values)]
    figures = []
    save_png = plots._save_png
    monkeypatch.setattr(plots, "_save_png",
                        lambda figure, path, dpi: figures.append(figure) or save_png(figure, path, dpi))
    plots.plot_learning_curves(rows, tmp_path / "bands.png", metrics=["eval_ood/success", "train/team_return"])
    success_axis, return_axis = figures[0].axes
    success_band = np.concatenate([p.vertices for c in success_axis.collections for p in c.get_paths()])
    return_band = np.concatenate([p.vertices for c in return_axis.collections for p in c.get_paths()])
    assert 0.45 - np.std([0.0, 0.9], ddof=1) < 0 < 1 < 0.45 + np.std([0.0, 0.9], ddof=1)  # ddof=1 as seed_mean_std
    assert success_band[:, 1].min() == 0.0 and success_band[:, 1].max() == 1.0
    assert return_band[:, 1].min() == pytest.approx(-1.0 - np.std([-3.0, 1.0], ddof=1))  # unbounded: not clipped


def test_parameter_count_chart(tmp_path):
    counts = {"QMIX": {"RNN-EXP": 103_000, "CASH": 43_000}, "MAPPO": {"RNN-EXP": 468_000, "CASH": 170_000}}
    assert_png(plots.plot_parameter_counts(counts, tmp_path / "params.png"))
    assert_png(plots.plot_parameter_counts({"CASH": 43_000, "RNN-IMP": 103_000}, tmp_path / "flat.png"))


def test_bad_plot_input(tmp_path):
    with pytest.raises(ValueError, match="no rows"):
        plots.plot_learning_curves([], tmp_path / "x.png")
    with pytest.raises(ValueError, match="metric 'makespan' has no rows"):
        plots.plot_learning_curves(tidy_rows(), tmp_path / "x.png", metrics=["makespan"])
    with pytest.raises(ValueError, match="window=0"):
        plots.rolling_mean([1.0, 2.0], 0)
    with pytest.raises(ValueError, match="parameter count -1"):
        plots.plot_parameter_counts({"CASH": -1}, tmp_path / "x.png")
    with pytest.raises(ValueError, match="does not exist"):
        plots.plot_learning_curves(tidy_rows(), tmp_path / "missing_dir" / "x.png")
    assert os.listdir(tmp_path) == []
