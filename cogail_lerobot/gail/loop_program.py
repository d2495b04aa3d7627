"""A function called many times in a row with arguments of the same shapes, compiled into one program
that is called without Dynamo.

The trainer's inner loops call three small programs about 850 times an update: the rollout's action
sampling and the discriminator's and PPO's optimiser steps. Through ``torch.compile`` each call first
runs Dynamo's frame (its guards on the modules, their config and the inputs, and the Python that unpacks
the arguments) and AOTAutograd's runtime wrappers: 0.1-0.2 ms a call, more than a tenth of a PPO step.
A ``LoopProgram`` traces the function once per signature of its arguments into one graph of aten ops
(``make_fx`` on fake tensors, ``torch.func`` transforms included) and compiles that graph with Inductor
(``torch._inductor.compile``, ``COMPILE_OPTIONS``); a call flattens the arguments to their tensors, looks
the program up by their signature and calls it with the tensors alone.

What the function reads besides its arguments is part of the program, so:

- the parameters and buffers of the ``modules`` it reads are the program's inputs (a module's tensors
  read anywhere else make the trace fail: fake tensors refuse real ones), gathered anew on the first call
  of each ``loop()`` and on every call outside one. Inside a loop nothing may replace them, nor change a
  module's structure or its training flags;
- plain Python values it reads (config fields, hyper-parameters, module attributes) are fixed when it is
  traced; the trainer's never change during a run;
- the signature is what the program's kernels assume: each tensor's shape, strides, dtype, device and
  gradient flag, the structure of containers (tuples, lists, dicts, dataclasses), plain values in the
  arguments, other objects by identity, the grad mode and the modules' training flags. A new signature
  traces and compiles anew, once (one trace and compile: tens of seconds, fewer with Inductor's cache).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor, nn
from torch.func import functional_call
from torch.fx.experimental.proxy_tensor import make_fx
from torch.utils._pytree import TreeSpec, tree_flatten, tree_unflatten

COMPILE_OPTIONS = {"cpp_wrapper": True}
"""Inductor's C++ wrapper calls the kernels without Python in between: a PPO step is about a hundred of
them, and the Python wrapper alone took longer than the kernels."""

_PLAIN = frozenset((bool, int, float, str, type(None)))


class LoopProgram:
    """``fn(*args, **kwargs)`` as one compiled program per signature of its arguments; called like
    ``fn``. ``modules``: those whose parameters and buffers ``fn`` reads. Consecutive calls run inside
    ``loop()``. The first ``state_args`` positional arguments are the loop's state: the same objects
    holding the same tensors at every call of a loop (changed in place only), read with the modules'."""

    def __init__(self, fn: Callable[..., Any], modules: Sequence[nn.Module] = (), state_args: int = 0):
        self._bound = _Bound(fn, modules)
        self.state_args = state_args
        self._programs: dict[tuple, _Program] = {}
        self._looping = False
        self._state: _ModuleState | None = None
        self._state_signatures: dict[tuple, int] = {}

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        state = self._state or self._gather_state(args[: self.state_args])
        if self._looping:
            self._state = state
        leaves: list[Tensor] = []
        signature: list = [torch.is_grad_enabled(), state.signature]
        _flatten((args[self.state_args :], kwargs), leaves, signature)
        key = tuple(signature)
        program = self._programs.get(key)
        if program is None:
            program = self._programs[key] = self._compile(state, args, kwargs, leaves)
        outputs = program.compiled(*program.inputs_of(state), *leaves)
        return tree_unflatten(list(outputs), program.outputs)

    @contextmanager
    def loop(self) -> Iterator[None]:
        """Consecutive calls: the modules' parameters and buffers and the state arguments are gathered
        on the first. A loop inside a loop is part of it."""
        if self._looping:
            yield
            return
        self._looping = True
        try:
            yield
        finally:
            self._looping, self._state = False, None

    def _gather_state(self, state_args: tuple) -> _ModuleState:
        named = [*self._bound.named_parameters(), *self._bound.named_buffers()]
        tensors = [tensor.detach() for _, tensor in named]
        signature = [(name, *_tensor_signature(t)) for (name, _), t in zip(named, tensors, strict=True)]
        signature += [module.training for module in self._bound.modules()]
        arg_tensors: list[Tensor] = []
        _flatten(state_args, arg_tensors, signature)
        # Interned: a call's signature holds the number, cheaper to hash than the tensors' metadata.
        number = self._state_signatures.setdefault(tuple(signature), len(self._state_signatures))
        return _ModuleState([name for name, _ in named], tensors, arg_tensors, number)

    def _compile(self, state: _ModuleState, args: tuple, kwargs: dict, leaves: list[Tensor]) -> _Program:
        outputs: list[TreeSpec] = []
        count = len(state.tensors)

        def flat(*inputs: Tensor) -> list[Tensor]:
            params = dict(zip(state.names, inputs[:count], strict=True))
            call_args, call_kwargs = _rebuild((args, kwargs), iter(inputs[count:]))
            values, spec = tree_flatten(functional_call(self._bound, params, call_args, call_kwargs))
            outputs.append(spec)
            return values

        try:
            graph = make_fx(flat, tracing_mode="fake")(*state.tensors, *state.arg_tensors, *leaves)
        except AssertionError as error:
            if "FakeTensor" not in str(error):
                raise
            raise ValueError(
                f"{getattr(self._bound.fn, '__qualname__', self._bound.fn)} reads a tensor that is neither "
                "one of its arguments nor a parameter or buffer of the modules its LoopProgram was given; "
                "pass that module in `modules` (or the tensor as an argument)."
            ) from error
        placeholders = [node for node in graph.graph.nodes if node.op == "placeholder"]
        # Module tensors the function never reads are left out of the program's inputs.
        used = [i for i, node in enumerate(placeholders[:count]) if node.users]
        for node in placeholders[:count]:
            if not node.users:
                graph.graph.erase_node(node)
        graph.recompile()
        example = [state.tensors[i] for i in used] + state.arg_tensors + leaves
        compiled = torch._inductor.compile(graph, example, options=COMPILE_OPTIONS)
        return _Program(compiled, outputs[0], used)


@dataclass
class _ModuleState:
    """The modules' parameters and buffers (detached) by name, the state arguments' tensors, and the
    number of their signature."""

    names: list[str]
    tensors: list[Tensor]
    arg_tensors: list[Tensor]
    signature: int


@dataclass
class _Program:
    compiled: Callable[..., Sequence[Tensor]]
    outputs: TreeSpec
    used: list[int]
    """Indices of the module tensors the program reads."""
    _last: tuple[_ModuleState, list[Tensor]] | None = None

    def inputs_of(self, state: _ModuleState) -> list[Tensor]:
        """The module tensors the program reads and the state arguments' tensors, picked once per
        gathered state."""
        if self._last is None or self._last[0] is not state:
            self._last = state, [state.tensors[i] for i in self.used] + state.arg_tensors
        return self._last[1]


class _Bound(nn.Module):
    """``fn`` as a module's forward, over the modules it reads, for ``functional_call`` to swap their
    tensors for the program's inputs."""

    def __init__(self, fn: Callable[..., Any], modules: Sequence[nn.Module]):
        super().__init__()
        self.fn = fn
        self.read = nn.ModuleList(modules)

    def forward(self, *args: Any, **kwargs: Any) -> Any:
        return self.fn(*args, **kwargs)


def _tensor_signature(tensor: Tensor) -> tuple:
    return tensor.shape, tensor.stride(), tensor.dtype, tensor.device, tensor.requires_grad


def _flatten(value: Any, leaves: list[Tensor], signature: list) -> None:
    """Append ``value``'s tensors to ``leaves`` and what the program assumes of it to ``signature``."""
    kind = type(value)
    if isinstance(value, Tensor):
        leaves.append(value)
        signature.append(_tensor_signature(value))
    elif isinstance(value, (tuple, list)):
        signature.append((kind, len(value)))
        for item in value:
            _flatten(item, leaves, signature)
    elif kind is dict:
        signature.append((kind, *value))
        for item in value.values():
            _flatten(item, leaves, signature)
    elif kind in _PLAIN:
        signature.append((kind, value))
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        signature.append(kind)
        for field in dataclasses.fields(value):
            _flatten(getattr(value, field.name), leaves, signature)
    else:
        signature.append((kind, id(value)))


def _rebuild(value: Any, leaves: Iterator[Tensor]) -> Any:
    """``value`` with its tensors, in ``_flatten``'s order, taken from ``leaves``."""
    kind = type(value)
    if isinstance(value, Tensor):
        return next(leaves)
    if isinstance(value, (tuple, list)):
        items = [_rebuild(item, leaves) for item in value]
        return kind(*items) if hasattr(kind, "_fields") else kind(items)
    if kind is dict:
        return {key: _rebuild(item, leaves) for key, item in value.items()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {
            field.name: _rebuild(getattr(value, field.name), leaves) for field in dataclasses.fields(value)
        }
        return dataclasses.replace(value, **fields)
    return value
