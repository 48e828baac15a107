"""docs/scenarios.md is generated from the scenario schema and must be up to date."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

from vegasim.report.docs import scenario_reference
from vegasim.scenario import field_docs

DOC = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"


def test_scenario_reference_is_up_to_date():
    assert DOC.read_text() == scenario_reference(), (
        "docs/scenarios.md is stale: run `python -m vegasim.report.docs > docs/scenarios.md`"
    )


def test_every_key_is_in_the_reference():
    text = scenario_reference()
    for key, _, _ in field_docs():
        assert f"| `{key}` |" in text


def test_policy_worked_example_runs(tmp_path, monkeypatch):
    """docs/policies.md's complete policy, exactly as written, runs without packaging: the
    contract checks pass and ``run_scenario(..., policy=...)`` plays it (on a reduced
    quickstart: the same call with the tiny test scene's overrides added)."""
    import re

    from test_run import TINY

    import vegasim.run

    text = (DOC.parent / "policies.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert "run_scenario(" in code and "PolicyBase" in code
    body = [
        ln
        for ln in code.splitlines()
        if ln.strip() and not ln.lstrip().startswith(("#", "from ", "import "))
    ]
    assert len(body) <= 15, f"the example policy should stay short ({len(body)} lines of code)"
    real = vegasim.run.run_scenario
    calls = []

    def reduced(scenario, **kw):
        kw["overrides"] = {**TINY, **(kw.get("overrides") or {})}
        kw["out"] = tmp_path / "biggest"
        calls.append(kw)
        return real(scenario, **kw)

    monkeypatch.setattr(vegasim.run, "run_scenario", reduced)
    monkeypatch.chdir(tmp_path)
    mod = types.ModuleType("policies_md_example")
    monkeypatch.setitem(sys.modules, "policies_md_example", mod)  # dataclasses look the module up
    exec(compile(code, "docs/policies.md", "exec"), mod.__dict__)
    assert len(calls) == 1
    summary = json.loads((tmp_path / "biggest" / "summary.json").read_text())
    assert summary["policy"] == "biggest-first" and summary["frames_shown"] > 0
    scenario = json.loads((tmp_path / "biggest" / "scenario.json").read_text())
    assert scenario["player"]["policy"] == "biggest-first"
    assert scenario["player"]["policy_params"] == {"weight": 0.5}
