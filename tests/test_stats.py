"""Seed aggregation, table layout and atomic writes."""

from __future__ import annotations

import csv
import io
import math
import os

import numpy as np
import pytest

from cashmarl import io as atomic_io
from cashmarl.evaluation import stats


def test_mean_and_std_match_numpy_with_ddof_one():
    values = [0.9, 0.7, 1.0, 0.55, 0.8]
    summary = stats.summarise_seeds(values, n_resamples=2000)
    assert summary.mean == pytest.approx(np.mean(values))
    assert summary.std == pytest.approx(np.std(values, ddof=1))
    assert summary.std != pytest.approx(np.std(values, ddof=0))
    assert summary.n == 5


def test_confidence_interval_contains_the_mean_and_shrinks_with_more_seeds():
    rng = np.random.default_rng(0)
    few = rng.normal(0.5, 0.2, size=5)
    many = rng.normal(0.5, 0.2, size=200)
    small = stats.summarise_seeds(few, n_resamples=2000)
    large = stats.summarise_seeds(many, n_resamples=2000)
    for summary in (small, large):
        assert summary.ci_low < summary.mean < summary.ci_high
    assert (large.ci_high - large.ci_low) < 0.5 * (small.ci_high - small.ci_low)
    # The interval is the mean's, not the data's: about 2 * 1.96 * sigma / sqrt(n) wide.
    assert (large.ci_high - large.ci_low) == pytest.approx(2 * 1.96 * np.std(many, ddof=1) / np.sqrt(200), rel=0.2)


def test_bootstrap_is_reproducible_and_level_matters():
    values = [0.2, 0.5, 0.9, 0.4]
    first = stats.summarise_seeds(values, n_resamples=1000, seed=3)
    again = stats.summarise_seeds(values, n_resamples=1000, seed=3)
    assert (first.ci_low, first.ci_high) == (again.ci_low, again.ci_high)
    narrow = stats.summarise_seeds(values, n_resamples=1000, confidence_level=0.5, seed=3)
    assert first.ci_low < narrow.ci_low and narrow.ci_high < first.ci_high


def test_one_seed_gives_nan_std_and_a_degenerate_interval():
    summary = stats.summarise_seeds([0.75])
    assert summary.mean == 0.75 and summary.n == 1
    assert math.isnan(summary.std)
    assert summary.ci_low == summary.ci_high == 0.75
    assert summary.cell() == "0.75 ± n/a"


def test_identical_seeds_give_zero_std_and_degenerate_interval():
    summary = stats.summarise_seeds([1.0, 1.0, 1.0])
    assert summary.std == 0.0
    assert summary.ci_low == summary.ci_high == 1.0


@pytest.mark.parametrize(
    "mean, std, decimals, expected",
    [(0.96, 0.1, 2, "0.96 ± 0.10"), (0.0, 0.0, 2, "0.00 ± 0.00"), (0.6666, 0.03333, 3, "0.667 ± 0.033")],
)
def test_cell_format(mean, std, decimals, expected):
    assert stats.format_mean_std(mean, std, decimals) == expected


def test_cell_with_interval():
    summary = stats.SeedSummary(mean=0.96, std=0.1, n=3, ci_low=0.9, ci_high=1.0)
    assert summary.cell(with_interval=True) == "0.96 ± 0.10 [0.90, 1.00]"


@pytest.mark.parametrize(
    "values, kwargs, message",
    [
        ([], {}, "non-empty"),
        ([0.1, float("nan")], {}, "finite"),
        ([0.1, 0.2], {"confidence_level": 1.5}, "confidence_level=1.5"),
        ([0.1, 0.2], {"method": "bias"}, "method='bias'"),
        ([0.1, 0.2], {"n_resamples": 0}, "n_resamples=0"),
    ],
)
def test_bad_summary_input(values, kwargs, message):
    with pytest.raises(ValueError, match=message):
        stats.summarise_seeds(values, **kwargs)


def test_values_at_last_timestep_takes_each_seeds_final_value():
    rows = [
        {"seed": 0, "timestep": 10, "value": 0.1},
        {"seed": 0, "timestep": 30, "value": 0.9},
        {"seed": 0, "timestep": 20, "value": 0.5},
        {"seed": 1, "timestep": 5, "value": 0.2},
    ]
    assert stats.values_at_last_timestep(rows) == {0: 0.9, 1: 0.2}


def table1_records():
    rng = np.random.default_rng(1)
    records = []
    for algorithm in ("QMIX", "MAPPO"):
        for architecture in ("RNN-IMP", "RNN-EXP", "CASH"):
            for task in ("Firefighting", "Mining"):
                for metric in stats.TABLE1_METRICS:
                    for seed in range(3):
                        records.append(
                            {"algorithm": algorithm, "architecture": architecture, "task": task,
                             "metric": metric, "seed": seed, "value": float(rng.uniform())}
                        )
    return records


@pytest.fixture(scope="module")
def table1():
    return stats.build_table(table1_records(), n_resamples=500)


def test_table_layout_follows_table_1(table1):
    assert table1.row_header == ("Algorithm", "Architecture")
    assert table1.rows[:3] == (("QMIX", "RNN-IMP"), ("QMIX", "RNN-EXP"), ("QMIX", "CASH"))
    assert len(table1.rows) == 6
    assert table1.columns == tuple((task, m) for task in ("Firefighting", "Mining") for m in stats.TABLE1_METRICS)
    values = [r["value"] for r in table1_records()
              if (r["algorithm"], r["architecture"], r["task"], r["metric"]) == ("MAPPO", "CASH", "Mining", "OOD SND")]
    cell = table1.cells[(("MAPPO", "CASH"), ("Mining", "OOD SND"))]
    assert cell.mean == pytest.approx(np.mean(values)) and cell.std == pytest.approx(np.std(values, ddof=1))


def test_markdown_and_csv_contents(table1, tmp_path):
    markdown_path, csv_path = stats.write_table(table1, tmp_path, "table1", title="Table 1")
    markdown = markdown_path.read_text(encoding="utf-8")
    lines = markdown.splitlines()
    assert lines[0] == "# Table 1"
    assert lines[2].startswith("| Algorithm | Architecture | Firefighting ID success | Firefighting OOD success |")
    cell = table1.cells[(("QMIX", "CASH"), ("Firefighting", "OOD SND"))]
    qmix_cash = next(line for line in lines if line.startswith("| QMIX | CASH |"))
    assert qmix_cash.split(" | ")[4] == cell.cell(with_interval=True)
    assert "n = 3" in markdown
    with open(csv_path, newline="", encoding="utf-8") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 6
    row = next(r for r in table if (r["Algorithm"], r["Architecture"]) == ("QMIX", "CASH"))
    assert float(row["Firefighting OOD SND mean"]) == cell.mean
    assert float(row["Firefighting OOD SND std"]) == cell.std
    assert int(row["Firefighting OOD SND n"]) == 3


def test_missing_cells_and_one_seed_render(tmp_path):
    records = [{"algorithm": "DAgger", "architecture": "CASH", "task": "Mining", "metric": "OOD SND",
                "seed": 0, "value": 0.06}]
    table = stats.build_table(
        records,
        row_order=[("DAgger", "CASH"), ("DAgger", "RNN-EXP")],
        column_order=[("Mining", "OOD success"), ("Mining", "OOD SND")],
    )
    markdown = stats.table_to_markdown(table)
    assert "| DAgger | CASH | – | 0.06 ± n/a [0.06, 0.06] |" in markdown
    assert "| DAgger | RNN-EXP | – | – |" in markdown
    rows = list(csv.reader(io.StringIO(stats.table_to_csv(table))))
    assert rows[1][2:7] == [""] * 5 and rows[1][8] == "nan"


def test_bad_table_input():
    record = {"algorithm": "QMIX", "architecture": "CASH", "task": "Mining", "metric": "OOD SND", "seed": 0,
              "value": 0.1}
    with pytest.raises(ValueError, match="seed 0"):
        stats.build_table([record, record])
    with pytest.raises(ValueError, match="lacks the key 'seed'"):
        stats.build_table([{k: v for k, v in record.items() if k != "seed"}])
    with pytest.raises(ValueError, match="not in the given row order"):
        stats.build_table([record], row_order=[("MAPPO", "CASH")])


def test_atomic_write_leaves_no_partial_file_when_the_writer_raises(tmp_path):
    target = tmp_path / "table.md"

    def failing_writer(f):
        f.write("half a table")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_io.atomic_write(target, failing_writer)
    assert not target.exists()
    assert os.listdir(tmp_path) == []

    atomic_io.atomic_write_text(target, "old\n")
    with pytest.raises(RuntimeError):
        atomic_io.atomic_write(target, failing_writer)
    assert target.read_text() == "old\n"  # the previous version survives
    assert target.stat().st_mode & 0o777 == 0o644  # not mkstemp's private 0600
    assert os.listdir(tmp_path) == ["table.md"]


def test_atomic_write_into_a_missing_directory_is_a_one_line_error(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        atomic_io.atomic_write_text(tmp_path / "missing" / "t.md", "x")
