"""The strict loader's confinement of `!include` and its size limits (issue 13)."""

from __future__ import annotations

import os
import time

import pytest

from engine.core.errors import YamlError
from engine.core.yamlio import (
    MAX_INCLUDES,
    MAX_NUMBER_CHARS,
    check_include_root,
    include_root_set,
    load_yaml,
    load_yaml_text,
)

SECRET = "SECRET_BYTES_9c1"


@pytest.fixture()
def tree(tmp_path):
    """root/ holds the graph side, outside/ a file nothing may include."""
    (tmp_path / "root" / "parts").mkdir(parents=True)
    (tmp_path / "outside").mkdir()
    (tmp_path / "outside" / "secret.yaml").write_text(f"{SECRET}: 1\n")
    (tmp_path / "root" / "parts" / "walk.yaml").write_text("match: walk\n")
    return tmp_path


def _refused(path, needle: str, **kw) -> YamlError:
    with pytest.raises(YamlError) as info:
        load_yaml(path, **kw)
    assert info.value.code == "Y003", info.value
    assert needle in str(info.value)
    assert SECRET not in str(info.value)
    return info.value


def test_relative_include_under_the_root_loads(tree):
    main = tree / "root" / "g.yaml"
    main.write_text("walk: !include parts/walk.yaml\nsame: !include parts/../parts/walk.yaml\n")
    assert load_yaml(main).data == {"walk": {"match": "walk"}, "same": {"match": "walk"}}


@pytest.mark.parametrize("target, needle", [
    ("../outside/secret.yaml", "leads outside the include root"),
    ("parts/../../outside/secret.yaml", "leads outside the include root"),
    ("/etc/passwd", "relative to the including file"),
    ("~/x.yaml", "relative to the including file"),
])
def test_paths_leading_out_are_refused_without_reading(tree, target, needle):
    main = tree / "root" / "g.yaml"
    main.write_text(f"x: !include {target}\n")
    error = _refused(main, needle)
    assert (error.line, error.col) == (1, 4)


def test_symlinks_out_devices_fifos_and_nul_are_refused(tree):
    root = tree / "root"
    os.symlink(tree / "outside" / "secret.yaml", root / "link.yaml")
    os.symlink("/dev/zero", root / "zero.yaml")
    os.mkfifo(root / "pipe.yaml")
    cases = {"link.yaml": "symlink leading outside", "zero.yaml": "symlink leading outside",
             "pipe.yaml": "FIFO", "parts": "a folder", '"walk\\0.yaml"': "NUL"}
    for target, needle in cases.items():
        (root / "g.yaml").write_text(f"x: !include {target}\n")
        started = time.monotonic()
        _refused(root / "g.yaml", needle)
        assert time.monotonic() - started < 5.0  # a FIFO is never waited on


def test_a_wider_root_admits_a_sibling_folder(tree):
    (tree / "root" / "game").mkdir()
    main = tree / "root" / "game" / "g.yaml"
    main.write_text("walk: !include ../parts/walk.yaml\n")
    _refused(main, "leads outside")
    assert load_yaml(main, include_root=tree / "root").data == {"walk": {"match": "walk"}}
    with include_root_set(tree / "root"):
        assert load_yaml(main).data == {"walk": {"match": "walk"}}
    with pytest.raises(YamlError, match="not a folder"):
        check_include_root(tree / "nowhere")


def test_include_fan_out_is_bounded(tree):
    root = tree / "root"
    (root / "leaf.yaml").write_text("1\n")
    root.joinpath("g.yaml").write_text("".join(f"k{i}: !include leaf.yaml\n" for i in range(MAX_INCLUDES + 1)))
    with pytest.raises(YamlError) as info:
        load_yaml(root / "g.yaml")
    assert info.value.code == "Y006" and "include" in info.value.message


def test_long_numbers_and_scalars_are_located_errors():
    with pytest.raises(YamlError) as info:
        load_yaml_text("a: 1\nb: " + "9" * 5000 + "\n", "g.yaml")
    assert (info.value.code, info.value.line, info.value.col) == ("Y006", 2, 4)
    assert str(MAX_NUMBER_CHARS) in info.value.message
    with pytest.raises(YamlError, match="too long"):
        load_yaml_text("a: '" + "x" * 100_000 + "'\n", "g.yaml")
    assert load_yaml_text("a: " + "9" * MAX_NUMBER_CHARS + "\n").data["a"] == int("9" * MAX_NUMBER_CHARS)


def test_merge_keys_are_linear_and_keep_marks():
    keys = "".join(f"  k{i}: {i}\n" for i in range(5000))
    text = f"base: &b\n{keys}" + "".join(f"m{j}:\n  <<: *b\n  own: {j}\n" for j in range(8))
    started = time.monotonic()
    doc = load_yaml_text(text, "g.yaml")
    assert time.monotonic() - started < 10.0  # was minutes: every merged key rescanned every mark
    assert doc.data["m3"]["k4999"] == 4999 and doc.data["m3"]["own"] == 3
    assert doc.mark(("m3", "k10")).line == 12  # a merged value keeps the mark of its definition
    assert doc.mark(("m3", "own")).line == 5001 + 3 * 3 + 3


def test_merge_expansion_is_bounded():
    text = "b: &b {" + ", ".join(f"k{i}: {i}" for i in range(3000)) + "}\n" + "".join(
        f"m{i}:\n  <<: *b\n" for i in range(100))
    with pytest.raises(YamlError, match="expands to more than"):
        load_yaml_text(text, "g.yaml")
