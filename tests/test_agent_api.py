"""The agent's public edges: Space, loading by algo, user errors, distilling any run."""

import dataclasses
import json

import gymnasium as gym
import pytest

from sreinforce.algorithms import load
from sreinforce.algorithms.reinforce import Reinforce
from sreinforce.algorithms.s_reinforce import SReinforce
from sreinforce.cli import main
from sreinforce.envs import make_env, space_info
from sreinforce.errors import UserError


def test_space_is_a_frozen_record_with_the_config_json_form():
    cart = space_info(make_env("CartPole-v0"))
    assert (cart.obs_dim, cart.discrete, cart.n) == (4, True, 2)
    assert cart.to_dict() == {"obs_dim": 4, "discrete": True, "n_actions": 2}
    box = space_info(make_env("Pendulum-v1"))
    assert box.n == 1 and box.to_dict() == {"obs_dim": 3, "discrete": False, "act_dim": 1,
                                            "low": [-2.0], "high": [2.0]}
    with pytest.raises(dataclasses.FrozenInstanceError):
        cart.obs_dim = 5


def test_load_picks_the_class_and_a_wrong_class_is_a_user_error(tmp_path):
    out = tmp_path / "r"
    Reinforce.from_preset("cartpole", seed=0, episodes=3, eval_episodes=1).learn(
        out=out, progress=False)
    record = json.loads((out / "config.json").read_text())
    assert record["space"] == {"obs_dim": 4, "discrete": True, "n_actions": 2}
    assert type(load(out)) is Reinforce and load(out).episode == 3
    with pytest.raises(UserError, match="holds a reinforce run, not s-reinforce"):
        SReinforce.load(out)
    env = load(out).make_env(render_mode="rgb_array")
    assert isinstance(env.action_space, gym.spaces.Discrete)


def test_no_formula_yet_is_a_user_error():
    agent = SReinforce.from_preset("demo", seed=0, episodes=5, eval_episodes=1)
    with pytest.raises(UserError, match="no formula yet"):
        agent.policy("symbolic")
    assert set(agent.policies()) == {"nn"}


def test_offline_distill_works_on_a_reinforce_run(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["train", "--preset", "cartpole", "--algo", "reinforce", "--episodes", "5",
                 "--eval-episodes", "1", "--sr-population", "50", "--sr-generations", "2",
                 "--quiet", "--out", str(out)]) == 0
    assert main(["distill", str(out), "--episodes", "2"]) == 0
    assert "pi(a0) = " in capsys.readouterr().out
    policy = json.loads((out / "policy_distilled.json").read_text())
    assert list(policy["expressions"]) == ["pi(a0)"]
