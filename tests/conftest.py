import os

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
