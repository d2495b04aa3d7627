"""A function compiled into one program per signature of its arguments and called without Dynamo: the
function's results, whatever changes between calls that the program must see."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from cogail_lerobot.gail.config import cpp_compiler
from cogail_lerobot.gail.loop_program import LoopProgram

pytestmark = pytest.mark.skipif(cpp_compiler() is None, reason="compiling needs a C++ compiler")


def scaled(module: nn.Module, x: torch.Tensor, power: int = 1) -> torch.Tensor:
    """Reads the module's parameters, a plain argument and the module's training flag."""
    return module(x) ** power * (2.0 if module.training else 3.0)


@pytest.fixture
def linear() -> nn.Linear:
    torch.manual_seed(0)
    return nn.Linear(3, 2)


def test_a_program_gives_what_the_function_gives_for_every_shape_value_and_flag(linear):
    program = LoopProgram(scaled, modules=[linear])
    small, large = torch.randn(4, 3), torch.randn(7, 3)
    with torch.no_grad():
        with program.loop():
            results = [program(linear, small), program(linear, large), program(linear, large, power=2)]
            results.append(program(linear, small))
        expected = [
            scaled(linear, small),
            scaled(linear, large),
            scaled(linear, large, 2),
            scaled(linear, small),
        ]
        linear.eval()
        results.append(program(linear, small))
        expected.append(scaled(linear, small))
    assert expected[-1].equal(expected[0] * 1.5)
    for result, reference in zip(results, expected, strict=True):
        assert result.shape == reference.shape
        torch.testing.assert_close(result, reference)


def test_parameters_changed_in_place_are_read_at_every_call_and_replaced_ones_at_the_next_loop(linear):
    program, x = LoopProgram(scaled, modules=[linear]), torch.randn(4, 3)
    with torch.no_grad():
        with program.loop():
            before = program(linear, x)
            linear.bias.add_(1.0)  # as an optimiser step does
            stepped = program(linear, x)
        linear.weight = nn.Parameter(torch.zeros(2, 3))
        replaced = program(linear, x)
    torch.testing.assert_close(stepped, before + 2.0)
    torch.testing.assert_close(replaced, (linear.bias * 2.0).expand(4, 2))


def test_state_arguments_are_written_in_place_by_the_program():
    def accumulate(totals: list[torch.Tensor], x: torch.Tensor) -> torch.Tensor:
        totals[0].copy_(totals[0] + x.sum(0))
        return totals[0] * 2

    program = LoopProgram(accumulate, state_args=1)
    totals, batches = [torch.zeros(3)], [torch.randn(5, 3) for _ in range(4)]
    with program.loop():
        doubled = [program(totals, x) for x in batches]
    expected = torch.stack(batches).sum((0, 1))
    torch.testing.assert_close(totals[0], expected)
    torch.testing.assert_close(doubled[-1], 2 * expected)


def test_a_function_reading_a_module_it_was_not_given_is_refused_with_the_fix(linear):
    program = LoopProgram(scaled)
    with pytest.raises(ValueError, match=r"scaled reads a tensor .* pass that module in `modules`"):
        program(linear, torch.randn(4, 3))
