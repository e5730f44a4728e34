"""Every measured figure of README.md and of the documentation's prose comes from a record
(docs/facts.py): README equals its template rendered with the records, and no page states a
measured-looking figure that is neither a fact nor an allowed definition."""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "docs"))

import facts  # noqa: E402


def test_every_figure_of_readme_and_the_docs_has_its_record():
    assert facts.problems() == []


def test_a_number_edited_by_hand_in_readme_fails(tmp_path, monkeypatch):
    text = facts.README.read_text()
    fsps = facts.values()["case_fsps_hz"]
    assert fsps in text
    edited = tmp_path / "README.md"
    edited.write_text(text.replace(fsps, "0.900", 1))
    monkeypatch.setattr(facts, "README", edited)
    found = facts.problems()
    assert any(p.startswith("README.md differs") for p in found), found
    # and writing it anew from the template puts the record's value back
    assert facts.write_readme()
    assert edited.read_text() == text
    assert not any(p.startswith("README.md differs") for p in facts.problems())


def test_a_typed_figure_on_a_page_is_found_and_a_fact_or_code_is_not():
    page = ("The nadir is 0.913 Hz after 2.48 s, 21.4 % better, {{ case_fsps_hz }} Hz "
            "with `0.5 s` in code and $0.25$ in maths, a 12 times speed-up.\n\n"
            "```python\nx = 0.7\n```\n% a comment 3.5 s\n")
    assert facts.unrecorded(page) == ["0.913 Hz", "2.48 s", "21.4 %", "12 times"]
    assert facts.unrecorded(page, allowed=["0.913 Hz", "2.48 s", "21.4 %", "12 times"]) == []
    # an allowed literal allows that string only, not a number that starts like it
    assert facts.unrecorded("0.9131 Hz", allowed=["0.913"]) == ["0.9131 Hz"]


def test_facts_equal_their_records():
    """A fact is its record's value, formatted: the stock case study's maximum deviations
    and the AMPC's share, read independently here from the landed report."""
    rep = json.loads((ROOT / "tests/data/landed/case-study-rts.json").read_text())
    v = facts.values()
    for k in ("fsps", "vic", "ampc", "causal_bound"):
        name = "case_causal_hz" if k == "causal_bound" else f"case_{k}_hz"
        assert v[name] == f"{rep['controllers'][k]['max_deviation_hz']:.3f}"
    assert v["case_ampc_share"] == f"{rep['share_of_bound']['ampc']:.2f}"
    val = json.loads((ROOT / "docs/study/validation.json").read_text())
    assert v["val_passed"] == str(val["summary"]["passed"])


def test_an_unknown_fact_or_a_missing_key_is_a_clear_error(monkeypatch):
    with pytest.raises(facts.FactError, match="unknown fact 'no_such_fact'"):
        facts.render("{{ no_such_fact }}")
    with pytest.raises(facts.FactError, match="has no 'controllers.nope"):
        facts.value("x", {"record": "case", "path": "controllers.nope.max_deviation_hz"})
    with pytest.raises(facts.FactError, match="not one of"):
        facts.value("x", {"record": "nope", "path": "a"})
    with pytest.raises(facts.FactError, match="needs record and path"):
        facts.value("x", {"format": ".3f"})


def test_the_docs_build_substitutes_the_facts():
    """conf.py hands every fact to MyST as a substitution."""
    conf = (ROOT / "docs" / "conf.py").read_text()
    assert "myst_substitutions = facts.values()" in conf
    assert '"substitution"' in conf
