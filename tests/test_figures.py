"""Figure scripts write their files atomically and refuse to overwrite results silently."""

import pytest

from rspm_drake.io import prepare_out_dir
from rspm_drake.reports import workspace as workspace_figure


def test_workspace_figure_writes_its_files_and_matches_the_documented_facts(tmp_path, paper):
    summary = workspace_figure.simulate(paper, resolution=25)
    workspace_figure.write_outputs(summary, tmp_path)
    assert (tmp_path / "workspace.png").stat().st_size > 10_000
    assert "| 30 |" in (tmp_path / "workspace.md").read_text()
    cubes = {a: (frac, cond) for a, frac, cond in summary["cubes"]}
    # rspm-model.md §2: the ±30° cube is reachable with cond <= 7.6; at 40° some corners are not.
    assert cubes[30][0] == 1.0 and cubes[30][1] <= 7.6
    assert cubes[40][0] < 1.0


def test_output_folders_are_never_overwritten_silently(tmp_path):
    out = prepare_out_dir(tmp_path / "run")
    (out / "result.txt").write_text("first")
    with pytest.raises(FileExistsError, match="--overwrite"):
        prepare_out_dir(out)
    assert prepare_out_dir(out, overwrite=True) == out


def test_cli_reports_bad_input_without_a_traceback(capsys):
    from rspm_drake.cli import main

    assert main(["selfcheck", "--robot", "/no/such/robot.yaml"]) == 2
    assert "No such file" in capsys.readouterr().err
    assert main([]) == 0  # help


def test_staged_directory_replaces_whole_or_not_at_all(tmp_path):
    from rspm_drake.io import staged_directory

    target = tmp_path / "report"
    with staged_directory(target) as staging:
        (staging / "a.txt").write_text("one")
    assert (target / "a.txt").read_text() == "one"
    with pytest.raises(FileExistsError, match="--overwrite"), staged_directory(target):
        pass
    with pytest.raises(RuntimeError), staged_directory(target, overwrite=True) as staging:
        (staging / "a.txt").write_text("half")
        raise RuntimeError("interrupted")
    assert (target / "a.txt").read_text() == "one"  # the failed write left it untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no staging debris
