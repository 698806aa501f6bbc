import subprocess
import sys

from conceptact.run_layout import EVALS_DIR, eval_path, eval_paths


def test_evaluations_are_listed_in_step_order_and_stray_files_are_ignored(tmp_path):
    for step in (12000, 3000, 900):
        eval_path(tmp_path, step).parent.mkdir(exist_ok=True)
        eval_path(tmp_path, step).write_text("{}")
    (tmp_path / EVALS_DIR / "step_final.json").write_text("{}")
    assert eval_path(tmp_path, 3000).name == "step_0003000.json"
    assert eval_paths(tmp_path) == [(s, eval_path(tmp_path, s)) for s in (900, 3000, 12000)]
    assert eval_paths(tmp_path / "no-such-run") == []


def test_the_sweeps_readers_name_run_files_without_loading_torch():
    code = (
        "import sys, conceptact.experiments.report, conceptact.experiments.sweep.status, "
        "conceptact.experiments.sweep.export; print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
