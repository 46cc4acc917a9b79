"""policy.json is user input: every field is checked on load, and nothing in it can reach the
exported Python module as code."""

import builtins
import importlib.util
import json

import gymnasium as gym
import numpy as np
import pytest

from sreinforce.errors import UserError
from sreinforce.policies.symbolic import SymbolicPolicy, load_policy

CODE = "__import__('builtins').sreinforce_sentinel()"


@pytest.fixture
def sentinel(monkeypatch):
    calls = []
    monkeypatch.setattr(builtins, "sreinforce_sentinel", lambda *a: calls.append(a) or 1,
                        raising=False)
    return calls


def _doc():
    pol = SymbolicPolicy.from_formulas(["0.52 - 2*s2 - 0.595*s3"], gym.spaces.Discrete(2),
                                       n_features=4)
    return json.loads(json.dumps(pol.to_json()))


def _import(path):
    spec = importlib.util.spec_from_file_location("exported_policy", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(("field", "value", "match"), [
    ("discrete", f"True\nimport os; {CODE}", "discrete must be true or false"),
    ("discrete", 1, "discrete must be true or false"),
    ("n", "2", "n must be an integer"),
    ("n", True, "n must be an integer"),
    ("n", 1, "n must be an integer in 2..10000"),
    ("n", 2**63, "n must be an integer in 2..10000"),
    ("outputs", f"remainder'\n{CODE}\n'", "outputs must be one of"),
    ("prob_rule", f"clip'; {CODE}; '", "prob_rule must be one of"),
    ("prob_eps", "0.001", "prob_eps must be a number"),
    ("prob_eps", float("nan"), "prob_eps must be a number"),
    ("prob_eps", 0.7, "prob_eps must be a number in (0, 0.5)"),
    ("std_floor", f"0.01\n{CODE}", "std_floor must be a number"),
    ("std_floor", 10**400, "std_floor must be a number"),  # beyond float64: no OverflowError
    ("low", [10**400, 1], "low must be a list of 2 numbers"),
    ("low", [f"-1); {CODE}; (", 1], "low must be a list of 2 numbers"),
    ("high", [1.0], "high must be a list of 2 numbers"),
    ("format_version", "1", "no format_version"),
    ("format_version", 7, "newer than this sreinforce"),
    ("expressions", [], "expressions must be an object"),
    ("expressions", {"pi(a0)); " + CODE: {}}, "unknown output"),
])
def test_crafted_fields_are_refused_naming_the_field(field, value, match, sentinel):
    doc = _doc()
    doc[field] = value
    with pytest.raises(UserError) as info:
        SymbolicPolicy.from_json(doc)
    assert match in str(info.value) and "\n" not in str(info.value)
    assert sentinel == []


@pytest.mark.parametrize(("path", "value", "match"), [
    (("variable_names",), ['s0"""; ' + CODE + '; """', "s1", "s2", "s3"],
     "not a Python identifier"),
    (("variable_names",), ["s0", "s1", "s2", "import"], "not a Python identifier"),
    (("variable_names",), "s0", "must be a list of strings"),
    (("tree",), {"const": "1); " + CODE}, "must be a float64 number"),
    (("tree",), {"const": True}, "must be a float64 number"),
    (("tree",), {"const": 10**400}, "must be a float64 number"),
    (("tree",), {"var": "0] + " + CODE + " + X[:, 0"}, "integer index"),
    (("tree",), {"var": 9}, "outside 0..3"),
    (("tree",), {"op": "cos(X[:,0]) + " + CODE + " or _cos", "args": [{"var": 0}]},
     "unknown function"),
    (("tree",), {"op": "cos", "args": [{"var": 0}], "code": CODE}, "malformed"),
    (("tree",), {"op": "add", "args": [{"var": 0}]}, "takes 2 argument"),
    (("format_version",), 2, "format_version 1"),
])
def test_crafted_formulas_are_refused(path, value, match, sentinel):
    doc = _doc()
    doc["expressions"]["pi(a0)"][path[0]] = value
    with pytest.raises(UserError) as info:
        SymbolicPolicy.from_json(doc)
    assert match in str(info.value) and "\n" not in str(info.value)
    assert sentinel == []


def test_display_and_unknown_fields_never_reach_code(tmp_path, sentinel):
    doc = _doc()
    doc["expressions"]["pi(a0)"]["infix"] = '"""\n' + CODE + '\n"""'
    doc["comment"] = "'''\n" + CODE
    pol = SymbolicPolicy.from_json(doc)
    path = tmp_path / "exported.py"
    path.write_text(pol.python())
    module = _import(path)
    assert sentinel == []
    obs = np.array([0.0, 0.0, 0.05, -0.1])
    np.testing.assert_allclose(module.probs(obs), pol.probs(obs))
    assert module.FORMULA_TEXT == str(pol).splitlines()


def test_discrete_module_has_no_bounds_and_latex_has_the_remainder():
    pol = SymbolicPolicy.from_json(_doc())
    src = pol.python()
    assert "LOW" not in src and "HIGH" not in src and "def gaussian" not in src
    lines = pol.latex().splitlines()
    assert lines[0].startswith(r"\pi(a_0) = ")
    assert lines[1] == r"\pi(a_1) = 1 - \pi(a_0)"
    three = SymbolicPolicy.from_formulas(["s0", "s1"], gym.spaces.Discrete(3), n_features=2)
    assert three.latex().splitlines()[-1] == r"\pi(a_2) = 1 - \pi(a_0) - \pi(a_1)"


def test_continuous_module_runs_with_infinite_bounds(tmp_path):
    box = gym.spaces.Box(np.array([-np.inf, -2.0], np.float32), np.array([np.inf, 2.0], np.float32))
    pol = SymbolicPolicy.from_formulas(["s0", "1/s1"], box, n_features=2)
    back = SymbolicPolicy.from_json(json.loads(json.dumps(pol.to_json())))
    path = tmp_path / "exported.py"
    path.write_text(back.python())
    module = _import(path)
    x = np.array([[0.3, 0.0], [np.nan, 2.0]])
    for got, want in zip(module.gaussian(x), pol.gaussian(x), strict=True):
        np.testing.assert_allclose(got, want)
    assert module.gaussian(x)[0][1] == pytest.approx([0.0, 0.5])  # NaN mean: centre, 0 if inf
    assert "PROB_EPS" not in back.python()


def test_from_formulas_width_comes_from_the_space_not_the_largest_variable(tmp_path):
    obs4 = np.array([0.0, 0.0, 0.05, -0.1])
    loose = SymbolicPolicy.from_formulas(["0.52 - 2*s2"], gym.spaces.Discrete(2))
    assert loose.act(obs4) == 1 and loose.probs(obs4) == pytest.approx([0.42, 0.58])
    const = SymbolicPolicy.from_formulas(["0.5"], gym.spaces.Discrete(2))
    assert const.probs(obs4) == pytest.approx([0.5, 0.5])
    path = tmp_path / "loose.py"
    path.write_text(SymbolicPolicy.from_json(json.loads(json.dumps(loose.to_json()))).python())
    assert _import(path).probs(obs4) == pytest.approx([0.42, 0.58])
    space = gym.spaces.Box(-1, 1, (4,))
    strict = SymbolicPolicy.from_formulas(["0.52 - 2*s2"], gym.spaces.Discrete(2),
                                          observation_space=space)
    assert strict.width == 4 and strict.act(obs4) == 1
    with pytest.raises(ValueError, match="shape"):
        strict.act(obs4[:3])
    assert SymbolicPolicy.from_formulas(["s0"], gym.spaces.Discrete(2), n_features=4).width == 4


@pytest.mark.parametrize("content", ["", "{", "null", "[1, 2]", '{"format_version": 1}',
                                     "\xff\xfe garbage"])
def test_load_policy_bad_files_are_one_line(tmp_path, content):
    path = tmp_path / "policy.json"
    path.write_bytes(content.encode("latin-1"))
    with pytest.raises(UserError) as info:
        load_policy(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
