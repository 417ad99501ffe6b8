"""Checkpoints you can trust: a changed, corrupted or swapped checkpoint is refused before it
is loaded, and with CTXTREE_SIGNING_KEY an unsigned or mis-signed run is refused."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from ctxtree.cli import main
from ctxtree.config.base import ConfigError
from ctxtree.integrity import KEY_ENV, MANIFEST_FILE, checkpoint_digest
from ctxtree.job import parse_job
from ctxtree.tree.composite import CompositePolicy
from ctxtree.tree.driver import run_job
from ctxtree.tree.store import TreeStore

from conftest import toy_job_data


@pytest.fixture(scope="module")
def signed_run(tmp_path_factory, ray_local):
    data = toy_job_data()
    run = tmp_path_factory.mktemp("signed") / "run"
    env = pytest.MonkeyPatch()
    env.setenv(KEY_ENV, "a-secret")
    try:
        run_job(parse_job(data), str(run))
    finally:
        env.undo()
    return run


def _copy(run: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    return copy


def _leaves(run: Path):
    return sorted(TreeStore(str(run)).read_tree().leaves(), key=lambda n: n.node_id)


def test_every_node_records_its_checkpoint_digest_and_the_run_loads(signed_run, monkeypatch):
    for node in TreeStore(str(signed_run)).read_tree().nodes.values():
        assert node.checkpoint_sha256 == checkpoint_digest(node.checkpoint)
    monkeypatch.setenv(KEY_ENV, "a-secret")
    CompositePolicy.load(signed_run)
    monkeypatch.delenv(KEY_ENV)
    CompositePolicy.load(signed_run)  # without a key: the digests still hold


def test_a_tampered_checkpoint_is_refused_in_one_line(signed_run, tmp_path, capsys):
    copy = _copy(signed_run, tmp_path)
    leaf = _leaves(copy)[0]
    target = max(
        (p for p in Path(leaf.checkpoint).rglob("*") if p.is_file()), key=lambda p: p.stat().st_size
    )
    blob = bytearray(target.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    target.write_bytes(bytes(blob))
    with pytest.raises(ConfigError, match=f"of node {leaf.node_id} differs from the digest"):
        CompositePolicy.load(copy)
    assert main(["serve", str(copy), "--port", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "differs from the digest" in err


def test_swapped_checkpoints_are_refused(signed_run, tmp_path):
    copy = _copy(signed_run, tmp_path)
    a, b = (Path(n.checkpoint) for n in _leaves(copy))
    held = a.with_name("held")
    a.rename(held)
    b.rename(a)
    held.rename(b)
    with pytest.raises(ConfigError, match="differs from the digest"):
        CompositePolicy.load(copy)


def test_with_a_key_unsigned_and_mis_signed_runs_are_refused(signed_run, tmp_path, monkeypatch):
    monkeypatch.setenv(KEY_ENV, "another-key")
    with pytest.raises(ConfigError, match="mis-signed"):
        CompositePolicy.load(signed_run)
    monkeypatch.setenv(KEY_ENV, "a-secret")
    changed = _copy(signed_run, tmp_path)
    manifest = json.loads((changed / MANIFEST_FILE).read_text())
    manifest["hmac_sha256"] = "0" * 64
    (changed / MANIFEST_FILE).write_text(json.dumps(manifest))
    with pytest.raises(ConfigError, match="mis-signed"):
        CompositePolicy.load(changed)
    (changed / MANIFEST_FILE).unlink()
    with pytest.raises(ConfigError, match="unsigned"):
        CompositePolicy.load(changed)
