"""What a run says about itself: the progress bar names what its numbers count (with several seeds the bar's steps
are per seed, the postfix rate counts every seed's env steps), and the commit a run records is the one its code was
loaded from."""

import numpy as np

from cashmarl.training import engine


def _bar_text(capsys, num_seeds: int) -> str:
    progress = engine._Progress(True, total_steps=1000, initial=0, num_seeds=num_seeds)
    progress.update(100, 1234.0, {"eval_id/success": np.array([1.0, 0.0, 0.5])[:num_seeds],
                                  "eval_ood/success": np.array([0.25, 0.75, 0.5])[:num_seeds]})
    progress.close()
    return capsys.readouterr().err


def test_several_seeds_name_per_seed_steps_and_all_seed_rate(capsys):
    text = _bar_text(capsys, 3)
    assert "train (3 seeds, steps per seed)" in text
    assert "env-steps/s, all seeds=1,234" in text
    assert "ID=0.50" in text and "OOD=0.50" in text  # the mean over seeds
    assert "100/1.00k" in text  # the bar advanced by this seed's 100 steps, of a per-seed budget of 1,000


def test_one_seed_keeps_the_short_labels(capsys):
    text = _bar_text(capsys, 1)
    assert "train:" in text and "seeds" not in text
    assert "env-steps/s=1,234" in text
    assert "ID=1.00" in text and "OOD=0.25" in text


def test_disabled_bar_writes_nothing(capsys):
    progress = engine._Progress(False, total_steps=1000, initial=0, num_seeds=3)
    progress.update(100, 1234.0, None)
    progress.close()
    assert capsys.readouterr().err == ""


def test_source_revision_is_asked_once_per_process(monkeypatch):
    # a long run must record the commit its code was loaded from, not the one the checkout has moved to by its end
    import subprocess

    from cashmarl import io

    answers = iter(["aaaaaaa\n", "", "bbbbbbb\n", ""])  # rev-parse, then status, per call

    def fake_run(*args, **kwargs):
        return subprocess.CompletedProcess(args, 0, stdout=next(answers), stderr="")

    io.source_revision.cache_clear()
    monkeypatch.setattr(io.subprocess, "run", fake_run)
    try:
        assert io.source_revision() == "aaaaaaa"
        assert io.source_revision() == "aaaaaaa"  # not "bbbbbbb": the first answer is kept
    finally:
        io.source_revision.cache_clear()
