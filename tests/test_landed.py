"""Every number the toolbox printed when its records were written is unchanged: the case
study's report (stock and calibrated), two of the sensitivity study's rows, to 1e-9 relative
(tests/data/landed/, see its README; the wall times excepted; the calibrated variant's AMPC to
1e-3, ``AMPC_CALIBRATED_RTOL``).

The stock case study is checked in the default suite (tests/test_case_study.py) and on the
docs build's own run (tests/test_docs.py); the calibrated one and the two sensitivity rows
here, marked slow: CI runs them after the default suite (``pytest -m slow``). The whole
sensitivity study's controllers are judged by the validation set now
(:mod:`vsps_toolbox.studies.validation`, ``vsps validate --set full``).
"""

from concurrent.futures import ProcessPoolExecutor

import pytest

from tests.landed import differences, jsonable, load
from vsps_toolbox.studies.case_study import case_study
from vsps_toolbox.studies.sensitivity import VARIATIONS, sensitivity

#: The runs are deterministic (CVODES, IPOPT and PIQP on fixed inputs, no noise): what moves
#: is rounding, far below this.
RTOL = 1e-9
#: The calibrated variant's AMPC sits on its speed floor through the nadir, where its active
#: set switches on rounding-level differences that its closed loop amplifies: the same code on
#: another machine (another CPU, so other SIMD paths in the BLAS under CVODES and PIQP) moved
#: its peak by 2.6e-5 relative. Its numbers (every path naming the AMPC) are held to this.
AMPC_CALIBRATED_RTOL = 1e-3
#: The sensitivity rows held: the stock case and the nuclear governors blocked.
PICKS = [0, 10]


@pytest.mark.slow
def test_the_calibrated_case_study_is_unchanged():
    with ProcessPoolExecutor(2) as ex:
        report = case_study(system="calibrated", executor=ex, progress=False).report
    landed, now = load("case-study-calibrated.json"), jsonable(report)
    diff = [d for d in differences(landed, now, RTOL) if "ampc" not in d.split(":")[0]]
    diff += [d for d in differences(landed, now, AMPC_CALIBRATED_RTOL)
             if "ampc" in d.split(":")[0]]
    assert not diff, "\n".join(diff)


def _rows(indices):
    with ProcessPoolExecutor(2) as ex:
        return sensitivity([VARIATIONS[i] for i in indices], executor=ex, progress=False).rows


@pytest.mark.slow
def test_sensitivity_rows_are_unchanged():
    """The stock case and a grid change (the nuclear governors blocked), with the bound."""
    diff = differences(load("sensitivity.json"), jsonable(_rows(PICKS)), RTOL)
    assert not diff, "\n".join(diff)
