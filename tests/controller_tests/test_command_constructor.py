"""The per-tick command constructor (controller/output_guards.py, ``make_command``).

Its docstring promises an ordinary, equally frozen instance equal to ``CommandFrame(*args)``,
and that it is only for frozen, slotted dataclasses without ``__post_init__`` whose only base
is ``object`` (anything else would skip a validation or lose a slot): each of those three
conditions alone makes it refuse.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import pytest

from controller.output_guards import _positional_constructor, make_command
from controller.signals import CommandFrame

VALUES = (True, False, 0.25, 1.0, 0.0, 0.5, -0.75, 1234.5, 3)


def test_make_command_equals_the_dataclass_constructor_and_is_frozen() -> None:
    made = make_command(*VALUES)
    assert type(made) is CommandFrame
    assert made == CommandFrame(*VALUES)
    assert dataclasses.astuple(made) == VALUES
    with pytest.raises(dataclasses.FrozenInstanceError):
        made.throttle = 0.0  # type: ignore[misc]


@dataclass(frozen=True, slots=True)
class _Plain:
    a: float
    b: int


@dataclass(frozen=True, slots=True)
class _Validated:
    a: float

    def __post_init__(self) -> None:
        if self.a < 0.0:
            raise ValueError("a < 0")


@dataclass(frozen=True)
class _NoSlots:
    a: float


class _Base:
    __slots__ = ()


@dataclass(frozen=True, slots=True)
class _Derived(_Base):
    a: float


def test_positional_constructor_builds_a_plain_slotted_dataclass() -> None:
    make = _positional_constructor(_Plain)
    assert make(1.5, 2) == _Plain(1.5, 2) and type(make(1.5, 2)) is _Plain


@pytest.mark.parametrize("cls", [_Validated, _NoSlots, _Derived])
def test_positional_constructor_refuses_what_it_cannot_build_faithfully(cls: type) -> None:
    # each of the three conditions on its own: a __post_init__, no slots, another base
    with pytest.raises(AssertionError):
        _positional_constructor(cls)
