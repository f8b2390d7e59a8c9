"""The fault-injection suite under pytest: every case handled, the counts printed."""

from __future__ import annotations

import pytest

from .fmu_cases import CASES as FMU_CASES
from .harness import CLI_CASES, CRASH, HANDLED, HANG, SILENT, TRACEBACK, counts, report, run_suite

NAMES = [c.name for c in CLI_CASES] + list(FMU_CASES)


@pytest.fixture(scope="module")
def outcomes(fmu_dir):
    found = run_suite(fmu_dir)
    print("\n" + report(found))
    return {o.case: o for o in found}


def test_no_crash_no_silent_value_no_traceback_no_hang(outcomes):
    total = counts(list(outcomes.values()))
    print(dict(total))
    assert (total[CRASH], total[SILENT], total[TRACEBACK], total[HANG]) == (0, 0, 0, 0), \
        report(list(outcomes.values()))
    assert total[HANDLED] == len(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_case(outcomes, name):
    outcome = outcomes[name]
    assert outcome.outcome == HANDLED, f"{name}: {outcome.outcome}: {outcome.detail}"
