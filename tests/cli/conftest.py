from __future__ import annotations

import pandas as pd
import pytest

from analysis.synthetic import SyntheticStudy, generate


@pytest.fixture(scope="session")
def paper_like_frame() -> pd.DataFrame:
    """A generated paper-like study (the defaults of analysis.synthetic)."""
    return generate(SyntheticStudy())
