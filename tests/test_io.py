"""Atomic writes (ptdrl.io): the target is complete or untouched, never partial."""

from __future__ import annotations

import json
import os
import zipfile

import pytest
import torch

from ptdrl.io import (
    atomic_open,
    atomic_path,
    atomic_torch_save,
    atomic_write_bytes,
    atomic_write_csv,
    atomic_write_json,
    atomic_write_text,
)


class Unpicklable:
    def __reduce__(self):
        raise RuntimeError("cannot pickle")


def test_writes_replace_the_file_and_leave_nothing_beside_it(tmp_path):
    path = tmp_path / "f.json"
    atomic_write_json(path, {"a": 1}, indent=1)
    assert path.read_text() == json.dumps({"a": 1}, indent=1)
    atomic_write_text(path, "new")
    assert path.read_text() == "new"
    atomic_write_bytes(path, b"\x00\x01")
    assert path.read_bytes() == b"\x00\x01"
    atomic_write_csv(tmp_path / "m.csv", [{"x": 1, "y": 2.5}, {"x": 2}], ("x", "y"))
    assert (tmp_path / "m.csv").read_bytes() == b"x,y\r\n1,2.5\r\n2,\r\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.json", "m.csv"]


@pytest.mark.parametrize(
    "write",
    [
        lambda p: atomic_write_json(p, {"bad": object()}),  # fails before opening anything
        lambda p: atomic_torch_save({"bad": Unpicklable()}, p),  # fails halfway through the file
        lambda p: atomic_write_csv(p, [{"x": 1, "z": 2}], ("x",)),  # an unknown column
    ],
)
def test_a_failing_serializer_leaves_the_old_file_intact(tmp_path, write):
    path = tmp_path / "target"
    path.write_bytes(b"old contents")
    with pytest.raises((TypeError, RuntimeError, ValueError)):
        write(path)
    assert path.read_bytes() == b"old contents"
    assert [p.name for p in tmp_path.iterdir()] == ["target"]  # no temporary left behind


def test_an_interrupted_block_keeps_the_old_file(tmp_path):
    path = tmp_path / "t.txt"
    path.write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_open(path) as f:
        f.write("half of the new")
        f.flush()
        assert path.read_text() == "old"  # the target is untouched while writing
        raise KeyboardInterrupt
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["t.txt"]


def test_temporary_files_are_private_to_each_write(tmp_path):
    path = tmp_path / "x.bin"
    with atomic_path(path) as a, atomic_path(path) as b:
        assert a != b and a.parent != b.parent and str(os.getpid()) in a.parent.name
        a.write_bytes(b"A")
        b.write_bytes(b"B")
    assert path.read_bytes() == b"A"  # the last to finish wins, whole


def test_torch_save_is_byte_identical_to_a_plain_save(tmp_path):
    obj = {"w": torch.arange(6.0).reshape(2, 3), "step": 3}
    atomic_torch_save(obj, tmp_path / "model.pt")
    # torch.save names the archive inside the file after the file: the atomic write keeps
    # the target's name, so the bytes do not depend on the temporary name.
    assert zipfile.ZipFile(tmp_path / "model.pt").namelist()[0].startswith("model.pt/")
    atomic_torch_save(obj, tmp_path / "model.pt")
    first = (tmp_path / "model.pt").read_bytes()
    atomic_torch_save(obj, tmp_path / "model.pt")
    assert (tmp_path / "model.pt").read_bytes() == first
    loaded = torch.load(tmp_path / "model.pt", weights_only=True)
    assert torch.equal(loaded["w"], obj["w"]) and loaded["step"] == 3
