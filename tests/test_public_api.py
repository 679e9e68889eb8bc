"""The public surface the issues name is importable from `engine` and resolves to real objects."""

import pytest

import engine


@pytest.mark.parametrize("name", engine.__all__)
def test_every_export_resolves(name):
    value = getattr(engine, name)
    assert value is not None
    assert name in dir(engine)


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        engine.nope  # noqa: B018


def test_errors_share_one_hierarchy():
    for name in ("BvhError", "SkeletonError", "YamlError", "DatabaseError", "SearchError", "GraphError", "MontageError"):
        assert issubclass(getattr(engine, name), engine.StatematchError)


def test_cli_lists_every_command_module():
    from engine.cli.main import COMMANDS, build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)
