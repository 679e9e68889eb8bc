"""A refused setting's fix names the default as the user writes it: a flag's as YAML's `true` / `false`."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from engine.core.settings_check import SettingsError, check_fields, flag, number

_RULES = {"on": flag(), "off": flag(), "rate": number(lo=0.0)}


@dataclass(frozen=True)
class _Knobs:
    on: bool = True
    off: bool = False
    rate: float = 0.25

    def __post_init__(self) -> None:
        check_fields(self, _RULES)


@pytest.mark.parametrize(("field", "written"), [("on", "true"), ("off", "false")])
def test_a_flags_hint_gives_its_default_as_yaml_writes_it(field: str, written: str) -> None:
    with pytest.raises(SettingsError) as caught:
        _Knobs(**{field: 1})
    hint = str(caught.value)
    assert f"the default {written}" in hint and "True" not in hint and "False" not in hint


def test_a_numbers_hint_still_gives_its_default() -> None:
    with pytest.raises(SettingsError, match=r"the default 0\.25"):
        _Knobs(rate=-1.0)
