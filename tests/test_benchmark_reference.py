"""The reference code's benchmark figures: one data file, and every ratio printed against it names its conditions.

Nothing here runs a benchmark: the formatting functions get made-up measured numbers.
"""

import copy
import importlib
import re
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
reference_figures = importlib.import_module("reference_figures")
train_throughput = importlib.import_module("train_throughput")
time_to_quality = importlib.import_module("time_to_quality")

# The like-for-like figures of issue 16 (reference eval off, 2-core CPU, jax 0.4.30): (case, compile s, env-steps/s).
ISSUE_16 = {("qmix-cash", 49, 2848), ("mappo-cash", 32, 3988), ("mappo-rnn-exp", 23, 1587)}


@pytest.fixture(scope="module")
def reference():
    return reference_figures.load()


def test_the_data_file_holds_the_like_for_like_figures_with_their_conditions(reference):
    like = [e for e in reference["throughput"] if e["like_for_like"]]
    assert {(e["case"], e["compile_s"], e["steady_env_steps_per_s"]) for e in like} == ISSUE_16
    for entry in like:
        assert entry["periodic_eval"] is False and entry["seeds"] == 1
        assert entry["software"] == "jax 0.4.30, flax 0.8.5" and entry["date"] == "2026-12"
        assert isinstance(entry["budget_env_steps"], int)
    # every case the benchmark can measure that has a reference figure is a registered case
    assert {e["case"] for e in reference["throughput"]} <= set(train_throughput.CASES)


@pytest.mark.parametrize("damage", ["drop_field", "eval_on_like_for_like", "unknown_rate_source", "duplicate_id"])
def test_a_damaged_data_file_is_rejected(reference, damage):
    data = copy.deepcopy(reference)
    first = data["throughput"][0]
    if damage == "drop_field":
        del first["date"]
    elif damage == "eval_on_like_for_like":
        first["periodic_eval"] = True
    elif damage == "unknown_rate_source":
        data["time_to_quality"][0]["rate_from"] = "no-such-entry"
    else:
        data["throughput"].append(dict(first))
    with pytest.raises((ValueError, KeyError)):
        reference_figures.validate(data)


def _fake_result(case, seeds, rate=20_000.0, compile_s=4.0):
    return {"case": case, "seeds": seeds, "env_steps_per_s": rate, "compile_s": compile_s}


def test_every_throughput_ratio_names_its_condition(reference):
    cells = sorted({(e["case"], e["seeds"]) for e in reference["throughput"]}) + [("dagger-cash", 1)]
    lines = train_throughput.format_comparisons([_fake_result(*cell) for cell in cells], reference)
    assert len(lines) == len(reference["throughput"])  # one line per reference entry; none for DAgger (no figure)
    for line in lines:
        assert re.search(r"\d+\.\d\dx", line)
        entry = next(e for e in reference["throughput"] if f"[{e['id']}]" in line)
        assert reference_figures.condition(entry) in line
        assert ("NOT like for like" in line) == (not entry["like_for_like"])
        assert ("periodic eval off in both" in line) == (not entry["periodic_eval"])
        assert entry["software"] in line and entry["machine"] in line and entry["date"] in line


def test_throughput_ratios_are_measured_over_reference(reference):
    line = train_throughput.format_comparisons([_fake_result("mappo-cash", 1, rate=3988 * 4, compile_s=4.0)],
                                               reference)[0]
    assert "= 4.00x" in line and "(8.0x shorter)" in line and "[mappo-cash-eval-off]" in line
    slow = train_throughput.format_comparisons([_fake_result("mappo-cash", 1, compile_s=64.0)], reference)[0]
    assert "(2.0x longer)" in slow


def test_time_to_quality_reference_is_budget_over_the_like_for_like_rate_plus_compile(reference):
    qmix = reference_figures.time_to_quality_reference(reference, "qmix")
    mappo = reference_figures.time_to_quality_reference(reference, "mappo")
    assert qmix["wall_s"] == pytest.approx(5_000_000 / 2848 + 49)
    assert mappo["wall_s"] == pytest.approx(10_000_000 / 3988 + 32)
    assert "like for like" in qmix["condition"] and "NOT" not in qmix["condition"]


def test_every_time_to_quality_ratio_names_its_condition(reference):
    rows = [{"reached": True, "wall_s": 100.0 + seed} for seed in range(4)] + [{"reached": False, "wall_s": 50.0}]
    for algo in ("qmix", "mappo"):
        line = time_to_quality.cell_summary(algo, "mining", rows, reference)
        condition = reference_figures.time_to_quality_reference(reference, algo)["condition"]
        assert condition in line and "reached 4/5 seeds" in line and "median 102 s" in line
    never = time_to_quality.cell_summary("qmix", "firefighting", [{"reached": False, "wall_s": 9.0}] * 5, reference)
    assert "not reached" in never and "misses" in never


def test_the_seed_benchmarks_print_one_line_per_seed_with_its_figures(capsys):
    """``seed_robustness.py`` and ``time_to_quality.py`` share one per-seed table (``print_seed_rows``)."""
    rows = [{"seed": 3, "reached": True, "env_steps": 1_250_000, "wall_s": 412.4, "compile_s": 8.26, "id": 0.97,
             "ood": 0.881},
            {"seed": 4, "reached": False, "env_steps": 3_000_000, "wall_s": 903.0, "compile_s": 7.0, "id": 0.5,
             "ood": 0.25}]
    time_to_quality.print_seed_rows(rows)
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 + len(rows)  # header, rule, one line per seed
    assert lines[0].split() == ["seed", "reached", "env", "steps", "wall", "s", "compile", "s", "ID", "OOD"]
    assert lines[2].split() == ["3", "True", "1,250,000", "412", "8.3", "0.97", "0.88"]
    assert lines[3].split() == ["4", "False", "3,000,000", "903", "7.0", "0.50", "0.25"]


def test_no_benchmark_script_or_doc_hard_codes_a_reference_figure(reference):
    """The data file is the one place: the scripts read it; prose may quote like-for-like figures only."""
    not_like = [e for e in reference["throughput"] if not e["like_for_like"]]
    for script in BENCHMARKS.glob("*.py"):
        text = script.read_text()
        for entry in reference["throughput"]:
            rate = entry["steady_env_steps_per_s"]
            assert not re.search(rf"\b{rate}\b|\b{rate:,}\b", text), f"{script.name} hard-codes {rate}"
    root = BENCHMARKS.parent
    for doc in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        text = doc.read_text()
        for entry in not_like:
            rate = entry["steady_env_steps_per_s"]
            assert not re.search(rf"\b{re.escape(f'{rate / 1000:g}k')}\b|\b{rate:,}\b env-steps/s", text), (
                f"{doc.name} quotes the not-like-for-like reference figure {rate}")
