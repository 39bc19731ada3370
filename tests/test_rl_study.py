"""scripts/rl_study.py keeps each finished unit and resumes; a folder refuses other settings."""
from __future__ import annotations

import argparse

import pytest
from conftest import load_script


@pytest.fixture(scope="module")
def rl_study():
    return load_script("rl_study")


def test_a_finished_unit_is_not_computed_again(rl_study, tmp_path):
    calls = []

    def compute():
        calls.append(1)
        return {"cost": 0.5, "gains": (1.0, 2.0)}

    first = rl_study.cached_unit(tmp_path, "unit", compute)
    second = rl_study.cached_unit(tmp_path, "unit", compute)
    assert first == second == {"cost": 0.5, "gains": [1.0, 2.0]}
    assert len(calls) == 1
    assert not list((tmp_path / "units").glob("*.tmp"))


def test_a_work_folder_refuses_other_settings(rl_study, tmp_path):
    args = rl_study.build_parser().parse_args([])
    rl_study.check_work_settings(tmp_path, args)
    rl_study.check_work_settings(tmp_path, args)  # same settings: resumes
    changed = argparse.Namespace(**dict(vars(args), tuner_budget=args.tuner_budget + 1))
    with pytest.raises(SystemExit, match="tuner_budget"):
        rl_study.check_work_settings(tmp_path, changed)
