"""Trajectories against saved references (scripts/reference_trajectories.py).

A change that moves or renames code without changing arithmetic must leave
both runs bit-identical. On the CPU and library versions the references were
saved with, the comparison is exact. Elsewhere another SIMD width rounds a
reduction differently, and the stiff contact and stick-slip grow those last-bit
differences: measured from znver3 references on znver4, up to 6e-7 of a signal's
largest value (closed-loop normal force) after 0.7 s. There the check allows 1e-5
of each signal's largest value, about 15 times that spread.
"""
from __future__ import annotations

import numpy as np
import pytest
from conftest import load_script


@pytest.fixture(scope="module")
def script():
    return load_script("reference_trajectories")


def test_trajectories_match_saved_references(script):
    saved = np.load(script.OUT)
    same_platform = all(str(saved[f"platform/{key}"]) == value for key, value in script.platform().items())
    now = script.trajectories()
    assert sorted(now) == sorted(k for k in saved.files if not k.startswith("platform/"))
    for name, array in now.items():
        reference = saved[name]
        assert array.shape == reference.shape, name
        if same_platform:
            assert np.array_equal(array, reference), f"{name}: not bit-identical to the saved reference"
        else:
            scale = float(np.abs(reference).max())
            np.testing.assert_allclose(array, reference, rtol=0.0, atol=1e-5 * scale, err_msg=name)

