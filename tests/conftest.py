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
