"""Every number the toolbox printed before the registry and the study runner is unchanged:
the case study's report (stock and calibrated), the sensitivity study's rows, to 1e-9
relative (tests/data/landed/, written by the landed commit; the wall times excepted).

The stock case study is checked in the default suite (tests/test_case_study.py) and on the
docs build's own run (tests/test_docs.py); the calibrated one, two of the sensitivity's
variations and the whole sensitivity study (15 variations, about 10 minutes on two cores)
here, marked slow: CI runs them after the default suite (``pytest -m slow``).
"""

from concurrent.futures import ProcessPoolExecutor

import pytest

from tests.landed import differences, jsonable, load
from vsps_toolbox.studies.case_study import case_study
from vsps_toolbox.studies.sensitivity import VARIATIONS, sensitivity

#: The runs are deterministic (CVODES, IPOPT and PIQP on fixed inputs, no noise): what moves
#: is rounding, far below this.
RTOL = 1e-9


@pytest.mark.slow
def test_the_calibrated_case_study_is_unchanged():
    with ProcessPoolExecutor(2) as ex:
        report = case_study(system="calibrated", executor=ex, progress=False).report
    diff = differences(load("case-study-calibrated.json"), jsonable(report), RTOL)
    assert not diff, "\n".join(diff)


def _rows(indices):
    with ProcessPoolExecutor(2) as ex:
        return sensitivity([VARIATIONS[i] for i in indices], executor=ex, progress=False).rows


@pytest.mark.slow
def test_sensitivity_rows_are_unchanged():
    """The stock case and a grid change (the nuclear governors blocked), with the bound."""
    landed = load("sensitivity.json")
    picks = [0, 10]
    diff = differences([landed[i] for i in picks], jsonable(_rows(picks)), RTOL)
    assert not diff, "\n".join(diff)


@pytest.mark.slow
def test_the_whole_sensitivity_study_is_unchanged():
    diff = differences(load("sensitivity.json"), jsonable(_rows(range(len(VARIATIONS)))), RTOL)
    assert not diff, "\n".join(diff)
