"""chem train --algo s-release: a schedule the user did not set scales with --n-iterations; one
the user set that fits no formula is refused before anything is written."""

import pytest

from sreinforce.chem.cli import scaled_schedule
from sreinforce.chem.config import ReleaseConfig, first_fit_iteration
from sreinforce.cli import main


@pytest.mark.parametrize(("n", "expected"), [
    (50, (5, 5, 11)), (20, (2, 5, 4)), (4, (1, 4, 1)), (2, (1, 2, 1)), (1, (1, 1, 1)),
])
def test_unset_schedule_scales_and_always_fits(n, expected):
    config, note = scaled_schedule(ReleaseConfig(algo="s-release", n_iterations=n), set())
    assert (config.sr_start, config.sr_every, config.is_start) == expected
    assert first_fit_iteration(config.validate()) is not None
    assert (note is None) == (n == 50)


def test_set_schedule_and_release_are_kept():
    given = ReleaseConfig(algo="s-release", n_iterations=3, sr_start=5)
    assert scaled_schedule(given, {"sr_start"}) == (given, None)
    release = ReleaseConfig(n_iterations=3)
    assert scaled_schedule(release, set()) == (release, None)


@pytest.mark.parametrize(("argv", "needle"), [
    (["--algo", "s-release", "--n-iterations", "3", "--sr-start", "5"],
     "no formula would be fitted: the first SR fit (--sr-start 5, every --sr-every 5) comes "
     "after the last iteration (--n-iterations 3); lower --sr-start"),
    (["--lr", "inf"], "lr must be a finite number, got inf"),
    (["--gamma", "nan"], "gamma must be a finite number"),
    (["--seed", "-1"], "seed must be in 0..4294967295, got -1"),
    (["--anchor-coef", "-1"], "anchor_coef must be >= 0 (0 = off), got -1.0"),
    (["--anchor-coef", "1", "--anchor-draw", "0"], "anchor_draw must be >= 1, got 0"),
])
def test_bad_chem_values_are_one_line_and_write_nothing(argv, needle, tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["chem", "train", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
    assert not out.exists()


def test_chem_out_that_is_a_file(tmp_path, capsys):
    afile = tmp_path / "f"
    afile.write_text("keep")
    assert main(["chem", "train", "--out", str(afile)]) == 2
    assert "is a file, not a directory" in capsys.readouterr().err
    assert afile.read_text() == "keep"
