import matplotlib
import pytest

matplotlib.use("Agg")


@pytest.fixture(scope="session")
def stock():
    from vsps_toolbox import load_unit

    return load_unit("paper-250MW")


@pytest.fixture(scope="session")
def ec(stock):
    from vsps_toolbox import EquivalentConstraints

    return EquivalentConstraints(stock)


def pytest_sessionstart(session):
    """Under mutmut (which forks each mutant's test run from a process that has run the
    suite), start with the models' caches empty, so that a mutant in a cached function runs."""
    import os
    import sys

    if "MUTANT_UNDER_TEST" not in os.environ:
        return
    for name, module in list(sys.modules.items()):
        if name.startswith(("vsps_toolbox.models", "vsps_toolbox.controllers",
                            "vsps_toolbox.symbolic.constraints", "vsps_toolbox.linear.loops")):
            for obj in list(vars(module).values()):
                clear = getattr(obj, "cache_clear", None)
                if callable(clear) and getattr(obj, "__module__", "") == name:
                    clear()


def pytest_collection_modifyitems(config, items):
    """Under mutmut, leave out the tests whose work runs in other processes (the CLI's
    subprocesses, process pools and Dask workers): a mutant is not visible there, and a
    cluster started from a forked mutant run can hang it."""
    import os

    if "MUTANT_UNDER_TEST" not in os.environ:
        return
    keep = [i for i in items if not (i.get_closest_marker("cli") or i.get_closest_marker("parallel"))]
    if len(keep) != len(items):
        config.hook.pytest_deselected(items=[i for i in items if i not in keep])
        items[:] = keep
