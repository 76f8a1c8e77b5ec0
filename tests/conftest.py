import pytest

from codegen.params import DEFAULT
from codegen.problems import specs


@pytest.fixture(scope="session")
def casadi_functions():
    """The CasADi Functions that generated/ was written from, evaluated by CasADi itself."""
    return {s.function.name(): s for s in specs(DEFAULT)}
