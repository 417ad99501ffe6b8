"""Commands on run directories and files that are missing, of the wrong kind, corrupt or
foreign: one line naming the path, exit 2, nothing changed."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ctxtree.cli import main
from ctxtree.envs.contexts import sample_contexts
from ctxtree.job import load_job
from ctxtree.tree.driver import _new_tree
from ctxtree.tree.node import NodeStatus
from ctxtree.tree.store import TreeStore

from conftest import JOBS, ctxtree_process


@pytest.fixture(scope="module")
def stored(tmp_path_factory) -> Path:
    """A real run directory of the demo toy as a start leaves it (job, contexts, root)."""
    run_dir = tmp_path_factory.mktemp("runs") / "toy"
    job = load_job(JOBS / "demo-toy.yaml")
    contexts = sample_contexts(job.contexts)
    TreeStore(str(run_dir)).start_or_resume(job, contexts, _new_tree(job, contexts))
    return run_dir


def _copy(stored: Path, tmp_path: Path, damage) -> Path:
    run_dir = tmp_path / "copy"
    shutil.copytree(stored, run_dir)
    damage(run_dir)
    return run_dir


def _truncate(name: str):
    return lambda d: (d / name).write_bytes((d / name).read_bytes()[:50])


def _flip(name: str):
    def damage(d: Path) -> None:
        raw = bytearray((d / name).read_bytes())
        raw[len(raw) // 2] ^= 0xFF
        raw[4:12] = b"\x00" * 8
        (d / name).write_bytes(bytes(raw))

    return damage


DAMAGE = {
    "truncated nodes": (_truncate("nodes.parquet"), "unreadable"),
    "byte-flipped nodes": (_flip("nodes.parquet"), "unreadable"),
    "garbage job.json": (lambda d: (d / "job.json").write_text("{garbage"), "job.json"),
    "job.json of another program": (lambda d: (d / "job.json").write_text("{}"), "job.json"),
    "no nodes.parquet": (lambda d: (d / "nodes.parquet").unlink(), "no nodes.parquet"),
    "no job.json": (lambda d: (d / "job.json").unlink(), "no job.json"),
}


def _refused(capsys, *argv: str) -> str:
    assert main(list(argv)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("verb", ["tree", "status", "report", "serve"])
@pytest.mark.parametrize("case", list(DAMAGE))
def test_damaged_run_directories_are_refused_naming_the_path(verb, case, stored, tmp_path, capsys):
    damage, needle = DAMAGE[case]
    run_dir = _copy(stored, tmp_path, damage)
    before = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    err = _refused(
        capsys, verb, str(run_dir), *(["--out", str(tmp_path / "r")] * (verb == "report"))
    )
    assert str(run_dir) in err and needle in err, err
    assert {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("verb", ["tree", "status", "report", "serve"])
def test_paths_that_are_not_run_directories_are_refused(verb, tmp_path, capsys):
    assert "does not exist" in _refused(capsys, verb, str(tmp_path / "nothing"))
    assert "is a file" in _refused(capsys, verb, str(JOBS / "demo-toy.yaml"))
    assert "no job.json" in _refused(capsys, verb, str(tmp_path))


@pytest.mark.parametrize(
    ("args", "needle"), [(["--watch", "0"], "--watch"), (["--watch", "--json"], "--json")]
)
def test_bad_watch_options_are_refused(args, needle, stored, capsys):
    assert needle in _refused(capsys, "status", str(stored), *args)


def test_watching_a_finished_run_prints_it_once_and_returns(stored, tmp_path, capsys):
    run_dir = _copy(stored, tmp_path, lambda d: None)
    store = TreeStore(str(run_dir))
    state = store.read_tree()
    state.nodes["0"].status = NodeStatus.FAILED
    store.write_tree(state)
    assert main(["status", str(run_dir), "--watch", "0.1"]) == 0
    out = capsys.readouterr().out
    assert out.count("-- ") == 1 and "1 failed" in out


def test_outputs_of_the_wrong_kind_are_refused(stored, tmp_path, capsys):
    err = _refused(capsys, "contexts", str(JOBS / "demo-toy.yaml"), "--out", str(tmp_path))
    assert "--out" in err
    assert [p.name for p in tmp_path.iterdir()] == []  # no temporary file left
    a_file = tmp_path / "taken.txt"
    a_file.write_text("x")
    err = _refused(capsys, "report", str(stored), "--out", str(a_file))
    assert "not a directory" in err and a_file.read_text() == "x"
    err = _refused(capsys, "train", str(JOBS / "demo-toy.yaml"), "--out", str(a_file))
    assert "--out" in err and "not a directory" in err and a_file.read_text() == "x"


@pytest.mark.parametrize(
    ("option", "value"), [("--env-steps", "0"), ("--env-steps", "-5"), ("--eval-episodes", "0")]
)
def test_train_options_out_of_range_are_refused(option, value, tmp_path, capsys):
    job = str(JOBS / "demo-toy.yaml")
    err = _refused(capsys, "train", job, "--out", str(tmp_path / "o"), option, value)
    assert option in err and not (tmp_path / "o").exists()


def test_a_refusal_is_quick_and_a_validate_is_quiet(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("[1, 2")
    _refused(capsys, "validate", str(bad))
    assert main(["validate", str(JOBS / "demo-toy.yaml")]) == 0
    assert capsys.readouterr().err == ""  # no RLlib notice


@pytest.mark.parametrize("job", ["contextual-asset-allocation", "dummy-pendulum"])
def test_validate_in_a_fresh_process_prints_no_library_banner(job):
    """Import-time notices (old gym's "unmaintained" banner under OR-Gym, CARL's warnings)."""
    proc = ctxtree_process("validate", str(JOBS / f"{job}.yaml"))
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0 and err == "", err
    assert f"job        {job}" in out


@pytest.mark.parametrize("case", ["truncated nodes", "byte-flipped nodes", "garbage job.json"])
def test_run_on_a_damaged_run_directory_is_refused_before_anything_starts(
    case, stored, tmp_path, capsys
):
    damage, _ = DAMAGE[case]
    run_dir = _copy(stored, tmp_path, damage)
    before = {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}
    err = _refused(capsys, "run", str(JOBS / "demo-toy.yaml"), "--run-dir", str(run_dir))
    assert ("stored file" in err or "--run-dir" in err) and str(run_dir) in err, err
    assert {p: p.read_bytes() for p in run_dir.rglob("*") if p.is_file()} == before


def test_quiet_keeps_warnings_only_and_verbose_adds_debug_lines(capsys):
    """Progress goes through logging: -q hides it, a warning still shows, with its prefix."""
    import logging

    from ctxtree.cli import main
    from ctxtree.console import configure, log

    assert main(["-q", "validate", str(JOBS / "demo-toy.yaml")]) == 0
    log("a progress line")
    log("a warning line", level=logging.WARNING)
    err = capsys.readouterr().err
    assert "a progress line" not in err and "] warning: a warning line" in err
    configure(logging.DEBUG)
    log("a debug line", level=logging.DEBUG)
    assert "a debug line" in capsys.readouterr().err
    configure()
