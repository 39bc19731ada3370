"""`fj-bench paper`'s long runs (`fj_gym.bench.paper_long`) resume from their evaluation log (issue 30)."""
from __future__ import annotations

import json

import pytest

from fj_gym.bench import paper_long
from fj_gym.bench.paper_long import long_run, read_log
from fj_gym.bench.toy import ToyProblem

QUIET = {"log": lambda text: None}


@pytest.fixture
def toy(monkeypatch):
    """The long runs on the analytic toy problem (no simulation): counts the points it is asked."""
    asked = []

    class Counting(ToyProblem):
        def evaluate(self, X):
            asked.append(len(X))
            return super().evaluate(X)

    monkeypatch.setattr(paper_long, "_problem", lambda form, scenario, budget, seed, objective, size:
                        Counting(budget=max(budget, 2), seed=seed))
    return asked


@pytest.mark.parametrize("tuner", ["afsa", "cmaes"])
def test_a_killed_run_resumes_from_its_log_to_the_same_bits(tmp_path, toy, tuner):
    """A run cut in its second batch continues from the log: the same incumbent and history as the
    unbroken run, and only the points the log lacks are evaluated again."""
    budget = 300
    settings = {"try_number": 2} if tuner == "afsa" else {}
    whole = long_run(tmp_path / "whole", tuner, "default", "short", budget, settings=settings, **QUIET)
    log = tmp_path / "whole" / "long" / f"{tuner}-default.jsonl"
    lines = log.read_text().splitlines()
    assert whole["evaluations"] == budget and len(lines) >= 3  # header + 2 batches or more
    killed = tmp_path / "killed" / "long" / f"{tuner}-default.jsonl"
    killed.parent.mkdir(parents=True)
    killed.write_text("\n".join(lines[:2]) + "\n" + lines[2][:10])  # a kill mid-write of the second batch
    toy.clear()
    resumed = long_run(tmp_path / "killed", tuner, "default", "short", budget, settings=settings, **QUIET)
    first_batch = len(json.loads(lines[1])["x"])
    assert resumed["simulated"] == whole["simulated"] - first_batch and sum(toy) == resumed["simulated"] + 2
    assert resumed["best_gains"] == whole["best_gains"] and resumed["history"] == whole["history"]
    assert resumed["validated"] == whole["validated"]


def test_a_log_of_other_settings_is_refused(tmp_path):
    path = tmp_path / "run.jsonl"
    header = {"tuner": "afsa", "budget": 5000}
    path.write_text(json.dumps({"tuner": "afsa", "budget": 1200}) + "\n")
    with pytest.raises(ValueError, match="run.jsonl.*budget"):
        read_log(path, header)
    batch = json.dumps({"x": [[1.0, 2.0, 3.0]], "cost": [0.9]})
    path.write_text(json.dumps({**header, "commit": "another"}) + "\n" + batch + "\n")
    assert read_log(path, header) == {(1.0, 2.0, 3.0): 0.9}  # the commit is recorded, not compared
    path.write_text(json.dumps(header) + "\n" + batch + "\nnot json\n"
                    + json.dumps({"x": [[4.0, 5.0, 6.0]], "cost": [0.8]}) + "\n")
    with pytest.raises(ValueError, match="line 3"):
        read_log(path, header)
    assert read_log(tmp_path / "absent.jsonl", header) == {}


@pytest.mark.parametrize("argv, needle", [
    (["tuner_name", "bogus"], "tuner_name"),
    (["objective", "bogus"], "objective"),
])
def test_bad_run_settings_name_the_argument(tmp_path, argv, needle):
    kwargs = {"tuner_name": "afsa", "objective": "single", argv[0]: argv[1]}
    with pytest.raises(ValueError, match=needle):
        long_run(tmp_path, kwargs["tuner_name"], "default", "short", 4, objective=kwargs["objective"], **QUIET)
