"""Trajectories against saved references (scripts/reference_trajectories.py).

A change that moves or renames code without changing arithmetic must leave
both runs bit-identical. On the CPU and library versions the references were
saved with, the comparison is exact; elsewhere (another SIMD width can round
a reduction differently) it allows a few ULPs over these short runs.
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
            np.testing.assert_allclose(array, reference, rtol=1e-9, atol=1e-12, err_msg=name)

