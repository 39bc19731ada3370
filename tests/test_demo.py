"""fj-demo's output folder: fresh by default, a bad --out is one line on stderr and exit 2."""
from __future__ import annotations

import pytest

from fj_gym.cli.demo import DEFAULT_OUT, fresh_default_folder, main


@pytest.mark.parametrize("make_bad, message", [
    (lambda root: (root / "a_file").write_text("x") and root / "a_file", "is not a folder"),
    (lambda root: (root / "used").mkdir() or (root / "used" / "old.md").write_text("x") and root / "used",
     "is not empty"),
    (lambda root: (root / "a_file").write_text("x") and root / "a_file" / "below", "cannot create"),
])
def test_bad_out_is_one_line_on_stderr_and_exit_2(tmp_path, capsys, make_bad, message):
    assert main(["--out", str(make_bad(tmp_path))]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1 and message in captured.err


def test_default_folder_is_fresh_under_the_working_directory(tmp_path):
    assert fresh_default_folder(tmp_path) == tmp_path / DEFAULT_OUT
    (tmp_path / DEFAULT_OUT).mkdir()
    assert fresh_default_folder(tmp_path) == tmp_path / DEFAULT_OUT, "an empty folder is reused"
    (tmp_path / DEFAULT_OUT / "perf.md").write_text("earlier run")
    assert fresh_default_folder(tmp_path) == tmp_path / f"{DEFAULT_OUT}-2"
