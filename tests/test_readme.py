"""The README's Python examples run as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks():
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_api_example_trains_and_prints_a_formula(capsys):
    first = _blocks()[0]
    assert len(first.strip().splitlines()) <= 6  # the short example stays short
    exec(compile(first, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "pi(a0) =" in out and "'mean':" in out


def test_readme_symbolic_example_prints_what_it_says(capsys):
    exec(compile(_blocks()[1], "README.md", "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "1 [0.4795 0.5205]"
    assert out[1:] == ["pi(a0) = 0.52 - 2*s2 - 0.595*s3", "pi(a1) = 1 - pi(a0)"]


def test_quick_start_is_two_make_commands():
    text = README.read_text()
    quick = text.split("## Quick start", 1)[1].split("```", 2)[1]
    assert quick.strip().splitlines() == ["make demo", "make test"]
