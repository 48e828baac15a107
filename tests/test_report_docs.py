"""docs/scenarios.md is generated from the scenario schema and must be up to date."""

from __future__ import annotations

from pathlib import Path

from vegasim.report.docs import scenario_reference
from vegasim.scenario import field_docs

DOC = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"


def test_scenario_reference_is_up_to_date():
    assert DOC.read_text() == scenario_reference(), (
        "docs/scenarios.md is stale: run `python -m vegasim.report.docs > docs/scenarios.md`")


def test_every_key_is_in_the_reference():
    text = scenario_reference()
    for key, _, _ in field_docs():
        assert f"| `{key}` |" in text


def test_policy_worked_example_runs(tmp_path, monkeypatch):
    """docs/policies.md's example, registered by name, plays a timeline run."""
    import re
    import sys
    import types

    from vegasim.policies import REGISTRY, get_policy

    text = (DOC.parent / "policies.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    mod = types.ModuleType("my_policies_biggest")
    monkeypatch.setitem(sys.modules, "my_policies_biggest", mod)  # dataclasses look the module up
    exec(compile(code, "docs/policies.md", "exec"), mod.__dict__)
    monkeypatch.setitem(REGISTRY, "biggest-first", "my_policies_biggest:BiggestFirst")
    assert get_policy("biggest-first", {"weight": 0.5}).weight == 0.5
    import _report_runs

    run = _report_runs.make_run(tmp_path / "b", policy="biggest-first", images=False, frames=8)
    import pandas as pd

    f = pd.read_csv(run / "frames.csv")
    assert len(f) > 0 and f.objects_computed.sum() > 0
