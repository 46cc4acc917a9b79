"""The callback hook: a False return stops cleanly; EvalCallback keeps the best policies."""

import json

import pytest
import torch

from sreinforce.algorithms.callbacks import EvalCallback
from sreinforce.algorithms.reinforce import Reinforce
from sreinforce.algorithms.s_reinforce import SReinforce
from sreinforce.cli import main
from sreinforce.errors import UserError
from sreinforce.runio import read_csv

QUICK = dict(episodes=40, eval_episodes=2, checkpoint_every=0)
SR = dict(sr_start=10, sr_every=5, is_start=15, is_stop=40, sr_population=60,
          sr_generations=2, sr_warm_population=40, sr_warm_generations=1, sr_sync=True)


def test_false_stops_cleanly_with_checkpoint_and_summary(tmp_path):
    seen = []

    def stop_at_seven(agent, row):
        seen.append((agent.episode, row["episode"], row["return"]))
        return False if agent.episode == 7 else None

    agent = Reinforce.from_preset("cartpole", seed=0, **QUICK)
    assert agent.learn(out=tmp_path / "r", progress=False, callback=stop_at_seven) is agent
    assert agent.episode == 7 and [s[0] for s in seen] == list(range(1, 8))
    assert all(a == b for a, b, _ in seen) and [s[2] for s in seen] == agent.returns
    rows = read_csv(tmp_path / "r" / "metrics.csv")
    assert len(rows) == 7
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["episodes"] == 7
    assert torch.load(tmp_path / "r" / "checkpoint.pt", weights_only=True)["episode"] == 7
    assert (tmp_path / "r" / "model.pt").exists()
    # the stopped run continues where it stopped
    resumed = Reinforce.resume(tmp_path / "r")
    assert resumed.remaining() == 33


def test_callbacks_leave_the_training_bytes_alone(tmp_path):
    for name, cb in (("plain", None), ("eval", [EvalCallback(5, episodes=2),
                                                 lambda agent, row: True])):
        SReinforce.from_preset("demo", seed=1, **QUICK, **SR).learn(
            out=tmp_path / name, progress=False, callback=cb)
    for f in ("metrics.csv", "policy.json", "sr_fits.csv"):
        assert (tmp_path / "plain" / f).read_bytes() == (tmp_path / "eval" / f).read_bytes()
    evals = read_csv(tmp_path / "eval" / "evaluations.csv")
    assert [(int(r["episode"]), r["policy"]) for r in evals][:3] == [
        (5, "nn"), (10, "nn"), (15, "nn")]  # the first formula is installed at 15
    assert {r["policy"] for r in evals} == {"nn", "symbolic"}
    for kind in ("nn", "symbolic"):  # "best" rows strictly improve on each other
        best = [float(r["mean"]) for r in evals if r["policy"] == kind and r["best"] == "1"]
        assert best and best == sorted(set(best))
        top = max(float(r["mean"]) for r in evals if r["policy"] == kind)
        assert best[-1] == top
    net = SReinforce.from_preset("demo", seed=1, **QUICK, **SR).net
    net.load_state_dict(torch.load(tmp_path / "eval" / "best_model.pt", weights_only=True))
    policy = json.loads((tmp_path / "eval" / "best_policy.json").read_text())
    assert list(policy["expressions"]) == ["pi(a0)"]


def test_cli_stop_at_return_exits_zero_with_a_finished_run(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["train", "--preset", "cartpole", "--algo", "reinforce", "--episodes", "60",
                 "--eval-episodes", "2", "--eval-freq", "5", "--n-eval-episodes", "2",
                 "--stop-at-return", "1", "--quiet", "--out", str(out)])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 5  # every CartPole return is >= 1
    assert (out / "best_model.pt").exists() and (out / "checkpoint.pt").exists()
    assert "run directory" in capsys.readouterr().out
    assert main(["train", "--preset", "cartpole", "--stop-at-return", "1", "--quiet",
                 "--out", str(tmp_path / "x")]) == 2
    assert "--stop-at-return needs --eval-freq" in capsys.readouterr().err


def test_bad_callbacks_are_user_errors(tmp_path):
    agent = Reinforce.from_preset("cartpole", seed=0, **QUICK)
    with pytest.raises(UserError, match="callback must be callable"):
        agent.learn(3, progress=False, callback=[42])
    with pytest.raises(UserError, match="needs a directory"):
        agent.learn(5, progress=False, callback=EvalCallback(5))
    with pytest.raises(UserError, match="every >= 1"):
        EvalCallback(0)
