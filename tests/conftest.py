import os

# two pytest-xdist workers share two cores: a multi-threaded BLAS in each would
# oversubscribe them (a 700x77 QR took 0.3-2 s instead of 3 ms under load); set
# before NumPy is first imported (matplotlib imports it)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib
import pytest
from hypothesis import settings

matplotlib.use("Agg")

# The suite's property tests draw the same examples on every run, so that CI
# is reproducible; HYPOTHESIS_PROFILE=explore searches afresh, with more examples.
settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False, max_examples=300)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def paper_arm():
    import controlarm

    return controlarm.planar_arm()
