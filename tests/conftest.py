import os

import pytest

os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels():
    """Compile the numba kernels once, before any test that measures a time limit."""
    from planners.warmup import warm_up

    warm_up()
