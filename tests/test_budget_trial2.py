"""Issue 26 (second field trial): the budget's figures, tables and coupled modes."""

import csv
import io

import numpy as np
import pytest

import hexlin
from hexlin.budget import budget, example_path
from hexlin.errors import ModelError


@pytest.fixture(scope="module")
def wheel_only():
    """The shipped wheel file alone (lines, no broadband), 10-1000 Hz, both BCs."""
    return budget("hexapod2", example_path("wheel_sources.toml"),
                  requirement=example_path("wheel_requirement.toml"), bc="both",
                  band_hz=(10.0, 1000.0), points=200)


# ----------------------------------------------------------------------------------
# 1. A figure kind the sources leave empty is refused in one line
# ----------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["spectra", "cumulative"])
def test_1_broadband_figures_without_a_broadband_source_are_refused(wheel_only, kind):
    with pytest.raises(ModelError, match=rf"^kind: '{kind}' needs a broadband source .*"
                                         r"available: lines$"):
        wheel_only.plot(kind)
    with pytest.raises(ModelError, match=r"available: lines, waterfall$"):
        wheel_only.results[0].plot(kind)

