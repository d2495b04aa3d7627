"""One optimiser step of the trainer's inner loops: loss, gradients, gradient clipping and Adam.

Eager, a step is autograd, ``clip_grad_norm_`` and the ``torch.optim.Adam`` the trainer built: the
reference. Compiled, the whole step is one program, traced and compiled by Inductor (``loop_program.py``):
``torch.func`` gradients of the same loss over the module's parameters, the clip and Adam's update as
tensor math. For networks of a few thousand weights a step is dozens of tiny kernels, and their dispatch
costs more than their arithmetic; one program fuses them, backward and optimiser included (about 1.8x
the steps of compiling the loss alone, ``benchmarks/minibatch_steps.py``).

Compiled steps run on flat copies of the trained parameters and their Adam state (``exp_avg``,
``exp_avg_sq``, ``step``), one per parameter group, taken when an inner loop (``OptimiserStep.loop``)
starts and written back into the module's own parameters and the optimiser's own state when it ends, so
``optimizer.state_dict()``, the LeRobot checkpoints and ``--resume`` are the same whichever way the steps
ran. The learning rate is read from the optimiser's param groups when a loop starts and passed as a
tensor, so a decaying rate does not recompile.

Either way, a step whose loss is not finite changes nothing (weights, moments, step counts): the trainer
can stop, naming the loss, with weights that never saw the NaN.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, NamedTuple

import torch
from torch import Tensor, nn
from torch.func import functional_call, grad_and_value

from cogail_lerobot.gail.loop_program import LoopProgram

LossFn = Callable[..., tuple[Tensor, dict[str, Tensor]]]
"""``loss_fn(module, *batch)``: the loss and its unweighted terms, detached."""

_ADAM_HYPER = ("betas", "eps", "weight_decay", "decoupled_weight_decay")


class OptimiserStep:
    """``step(*batch)``: one optimiser step of ``module`` on the loss ``loss_fn(module, *batch)``.

    Returns the loss and its terms. ``grad_clip_norm`` clips the gradients' total norm as
    ``clip_grad_norm_`` does (None: no clipping). ``compiled`` needs a ``torch.optim.Adam`` (or AdamW)
    without amsgrad, and compiles on its first call. An inner loop runs its steps inside ``loop()``.
    """

    def __init__(
        self,
        module: nn.Module,
        optimizer: torch.optim.Optimizer,
        loss_fn: LossFn,
        grad_clip_norm: float | None = None,
        compiled: bool = False,
    ):
        self.module, self.optimizer, self.loss_fn = module, optimizer, loss_fn
        self.grad_clip_norm = grad_clip_norm
        self.compiled = compiled
        self._params = [p for group in optimizer.param_groups for p in group["params"]]
        if compiled:
            _check_adam(optimizer)
            self._loss_module = _BoundLoss(module, loss_fn)
            self._names = _parameter_names(module, self._params)
            self._groups: list[_Group] | None = None
            self._looping = False
            self._flat: _FlatState | None = None
            self._compiled_update = LoopProgram(self._update, [module], state_args=len(_FlatState._fields))

    def __call__(self, *batch: Any, **kwargs: Any) -> tuple[Tensor, dict[str, Tensor]]:
        if not self.compiled:
            loss, terms = self.loss_fn(self.module, *batch, **kwargs)
            if torch.isfinite(loss):
                self.optimizer.zero_grad()
                loss.backward()
                if self.grad_clip_norm is not None:
                    torch.nn.utils.clip_grad_norm_(self._params, self.grad_clip_norm, foreach=True)
                self.optimizer.step()
            return loss, terms
        if not self._looping:
            with self.loop():
                return self(*batch, **kwargs)
        if self._groups is None:
            self._groups = self._trained_groups(batch, kwargs)
        if self._flat is None:
            self._flat = self._gather()
        return self._compiled_update(*self._flat, batch, kwargs)

    @contextmanager
    def loop(self) -> Iterator[None]:
        """Consecutive steps. Compiled, they share one flat copy per parameter group of the parameters and
        their Adam state, written back into the module and the optimiser when the loop ends, however it
        ends: a call passes four tensors per group instead of four per parameter (the call's own cost
        grows with its inputs: about a tenth of a PPO step), and Adam updates a group in one go.

        The learning rates are read at the loop's first step. Inside the loop nothing else may read or
        change the parameters, the optimiser's state or its learning rates.
        """
        if not self.compiled or self._looping:
            yield
            return
        self._looping = True
        try:
            with self._compiled_update.loop():
                yield
        finally:
            self._looping = False
            if self._flat is not None:
                self._scatter(self._flat)
                self._flat = None

    def _trained_groups(self, batch: tuple, kwargs: dict) -> list[_Group]:
        """The parameter groups the loss reaches, each with the parameters it reaches: autograd leaves the
        others without a gradient and Adam skips them (no moment decay, no step count), where
        ``torch.func`` would give them zeros."""
        loss, _ = self.loss_fn(self.module, *batch, **kwargs)
        grads = iter(torch.autograd.grad(loss, self._params, allow_unused=True))
        groups, first = [], 0
        for k, group in enumerate(self.optimizer.param_groups):
            reached = [i for i in range(first, first + len(group["params"])) if next(grads) is not None]
            first += len(group["params"])
            if reached:
                hyper = {key: group[key] for key in _ADAM_HYPER}
                shapes = [self._params[i].shape for i in reached]
                groups.append(_Group(k, reached, [self._names[i] for i in reached], shapes, hyper))
        return groups

    def _gather(self) -> _FlatState:
        """Flat copies of the trained parameters and their Adam state (created as ``torch.optim.Adam``
        would at its first step if missing), and each group's learning rate."""
        flat = _FlatState([], [], [], [], [])
        for group in self._groups:
            params = [self._params[i] for i in group.indices]
            for param in params:
                if not self.optimizer.state[param]:
                    self.optimizer.state[param] = _initial_state(param, self.optimizer.defaults)
            states = [self.optimizer.state[param] for param in params]
            flat.params.append(torch.cat([param.detach().reshape(-1) for param in params]))
            flat.exp_avgs.append(torch.cat([state["exp_avg"].reshape(-1) for state in states]))
            flat.exp_avg_sqs.append(torch.cat([state["exp_avg_sq"].reshape(-1) for state in states]))
            flat.steps.append(torch.stack([state["step"].to(torch.float32) for state in states]))
            flat.lrs.append(torch.tensor(float(self.optimizer.param_groups[group.index]["lr"])))
        return flat

    @torch.no_grad()
    def _scatter(self, flat: _FlatState) -> None:
        """Write the flat copies back into the module's parameters and the optimiser's state."""
        for k, group in enumerate(self._groups):
            parts = zip(*(group.views(tensors[k]) for tensors in flat[:3]), flat.steps[k], strict=True)
            for i, (param, exp_avg, exp_avg_sq, step) in zip(group.indices, parts, strict=True):
                state = self.optimizer.state[self._params[i]]
                self._params[i].copy_(param)
                state["exp_avg"].copy_(exp_avg)
                state["exp_avg_sq"].copy_(exp_avg_sq)
                state["step"].copy_(step)

    def _update(
        self,
        params: list[Tensor],
        exp_avgs: list[Tensor],
        exp_avg_sqs: list[Tensor],
        steps: list[Tensor],
        lrs: list[Tensor],
        batch: tuple,
        kwargs: dict,
    ) -> tuple[Tensor, dict[str, Tensor]]:
        """The whole step on the flat copies, written into them."""

        def loss(flats: list[Tensor]) -> tuple[Tensor, dict[str, Tensor]]:
            named = {}
            for group, flat in zip(self._groups, flats, strict=True):
                named |= dict(zip(group.names, group.views(flat), strict=True))
            return functional_call(self._loss_module, named, batch, kwargs)

        grads, (value, terms) = grad_and_value(loss, has_aux=True)(params)
        if self.grad_clip_norm is not None:
            norms = [
                torch.linalg.vector_norm(part)
                for group, grad in zip(self._groups, grads, strict=True)
                for part in group.views(grad)
            ]
            total = torch.linalg.vector_norm(torch.stack(norms))
            scale = (self.grad_clip_norm / (total + 1e-6)).clamp(max=1.0)
            grads = [g * scale for g in grads]
        finite = torch.isfinite(value)
        for k, group in enumerate(self._groups):
            step = steps[k] + 1
            sizes = [shape.numel() for shape in group.shapes]
            new = _adam(params[k], grads[k], exp_avgs[k], exp_avg_sqs[k], step, sizes, lrs[k], **group.hyper)
            for old, updated in zip((params[k], exp_avgs[k], exp_avg_sqs[k], steps[k]), new, strict=True):
                old.copy_(torch.where(finite, updated, old))
        return value, terms


@dataclass
class _Group:
    """A parameter group's trained parameters, as the flat copies lay them out."""

    index: int
    """The group's place in the optimiser's param groups."""
    indices: list[int]
    names: list[str]
    shapes: list[torch.Size]
    hyper: dict[str, Any]
    """Adam's settings but the learning rate, read once."""

    def views(self, flat: Tensor) -> list[Tensor]:
        """A flat tensor of the group cut into its parameters' shapes."""
        parts = flat.split([shape.numel() for shape in self.shapes])
        return [part.view(shape) for part, shape in zip(parts, self.shapes, strict=True)]


class _FlatState(NamedTuple):
    """Per trained parameter group: the parameters, Adam's moments (each one flat tensor), each
    parameter's step count and the learning rate."""

    params: list[Tensor]
    exp_avgs: list[Tensor]
    exp_avg_sqs: list[Tensor]
    steps: list[Tensor]
    lrs: list[Tensor]


class _BoundLoss(nn.Module):
    """``loss_fn(module, ...)`` as a module's forward, for ``functional_call`` to swap its parameters."""

    def __init__(self, module: nn.Module, loss_fn: LossFn):
        super().__init__()
        self.module, self.loss_fn = module, loss_fn

    def forward(self, *batch: Any, **kwargs: Any) -> tuple[Tensor, dict[str, Tensor]]:
        return self.loss_fn(self.module, *batch, **kwargs)


def _adam(
    param: Tensor,
    grad: Tensor,
    exp_avg: Tensor,
    exp_avg_sq: Tensor,
    step: Tensor,
    sizes: list[int],
    lr: Tensor,
    betas: tuple[float, float],
    eps: float,
    weight_decay: float,
    decoupled_weight_decay: bool,
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """``torch.optim.Adam``'s update of the flat parameters of a group, out of place: (param, exp_avg,
    exp_avg_sq, step). ``step`` holds each parameter's step count after this step, ``sizes`` each
    parameter's number of elements."""
    beta1, beta2 = betas
    if weight_decay:
        if decoupled_weight_decay:
            param = param * (1 - lr * weight_decay)
        else:
            grad = grad + weight_decay * param
    exp_avg = exp_avg.lerp(grad, 1 - beta1)
    exp_avg_sq = exp_avg_sq * beta2 + (1 - beta2) * grad * grad
    # 1 - beta ** step as -expm1(step log beta): in float32 the plain form is off by 1e-5 of itself for
    # beta2 = 0.999, where torch's kernels compute it in double.
    step_size = lr / -torch.expm1(step * math.log(beta1))
    bias_correction2_sqrt = (-torch.expm1(step * math.log(beta2))).sqrt()

    def per_element(per_param: Tensor) -> Tensor:
        return torch.cat([value.expand(size) for value, size in zip(per_param, sizes, strict=True)])

    denom = exp_avg_sq.sqrt() / per_element(bias_correction2_sqrt) + eps
    return param - per_element(step_size) * exp_avg / denom, exp_avg, exp_avg_sq, step


def _initial_state(param: Tensor, defaults: dict[str, Any]) -> dict[str, Tensor]:
    """The state ``torch.optim.Adam`` gives a parameter at its first step (fused or capturable: a step
    count on the parameter's device)."""
    on_device = defaults["fused"] or defaults["capturable"]
    step = torch.zeros((), dtype=torch.float32, device=param.device if on_device else "cpu")
    return {
        "step": step,
        "exp_avg": torch.zeros_like(param, memory_format=torch.preserve_format),
        "exp_avg_sq": torch.zeros_like(param, memory_format=torch.preserve_format),
    }


def _check_adam(optimizer: torch.optim.Optimizer) -> None:
    unsupported = [
        flag for flag in ("amsgrad", "maximize", "differentiable") if optimizer.defaults.get(flag, False)
    ]
    if not isinstance(optimizer, torch.optim.Adam) or unsupported:
        raise ValueError(
            f"A compiled optimiser step runs Adam or AdamW without amsgrad, maximize or differentiable; "
            f"got {type(optimizer).__name__} {unsupported or ''}. Train eager with compile_losses=false."
        )


def _parameter_names(module: nn.Module, params: list[Tensor]) -> list[str]:
    """The name, as ``functional_call`` on a ``_BoundLoss`` sees it, of each optimised parameter."""
    names = {id(p): f"module.{name}" for name, p in module.named_parameters()}
    missing = [i for i, p in enumerate(params) if id(p) not in names]
    if missing:
        raise ValueError(f"The optimiser holds parameters that are not the module's (indices {missing}).")
    return [names[id(p)] for p in params]
