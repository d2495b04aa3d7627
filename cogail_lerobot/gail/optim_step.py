"""One optimiser step of the trainer's inner loops: loss, gradients, gradient clipping and Adam.

Eager, a step is autograd, ``clip_grad_norm_`` and the ``torch.optim.Adam`` the trainer built: the
reference. Compiled, the whole step is one ``torch.compile`` program: ``torch.func`` gradients of the same
loss over the module's parameters, the clip and Adam's update as tensor math. For networks of a few
thousand weights a step is dozens of tiny kernels, and their dispatch costs more than their arithmetic;
one program fuses them, backward and optimiser included (about 1.5x the steps of compiling the loss alone,
``benchmarks/minibatch_steps.py``).

The compiled step reads and writes the module's own parameters and the optimiser's own state
(``exp_avg``, ``exp_avg_sq``, ``step``) in place, so ``optimizer.state_dict()``, the LeRobot checkpoints
and ``--resume`` are the same whichever way the steps ran. The learning rate is read from the
optimiser's param groups at every step and passed as a tensor, so a decaying rate does not recompile.

Either way, a step whose loss is not finite changes nothing (weights, moments, step counts): the trainer
can stop, naming the loss, with weights that never saw the NaN.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor, nn
from torch.func import functional_call, grad_and_value

LossFn = Callable[..., tuple[Tensor, dict[str, Tensor]]]
"""``loss_fn(module, *batch)``: the loss and its unweighted terms, detached."""

_ADAM_HYPER = ("betas", "eps", "weight_decay", "decoupled_weight_decay")

COMPILE_OPTIONS = {"cpp_wrapper": True}
"""Inductor's C++ wrapper calls the kernels without Python in between: a PPO step is about a hundred of
them, and the Python wrapper alone took longer than the kernels."""


class OptimiserStep:
    """``step(*batch)``: one optimiser step of ``module`` on the loss ``loss_fn(module, *batch)``.

    Returns the loss and its terms. ``grad_clip_norm`` clips the gradients' total norm as
    ``clip_grad_norm_`` does (None: no clipping). ``compiled`` needs a ``torch.optim.Adam`` (or AdamW)
    without amsgrad, and compiles on its first call.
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
            # Betas, eps and weight decay are read once; the learning rate at every step.
            self._groups = [k for k, group in enumerate(optimizer.param_groups) for _ in group["params"]]
            self._hyper = [{key: group[key] for key in _ADAM_HYPER} for group in optimizer.param_groups]
            self._trained: list[int] | None = None
            self._tensors: tuple[list[Tensor], ...] | None = None
            self._tensors_of: dict | None = None
            self._compiled_update = torch.compile(self._update, dynamic=False, options=COMPILE_OPTIONS)

    def __call__(self, *batch: Any, **kwargs: Any) -> tuple[Tensor, dict[str, Tensor]]:
        if self.compiled:
            return self._compiled_step(batch, kwargs)
        loss, terms = self.loss_fn(self.module, *batch, **kwargs)
        if torch.isfinite(loss):
            self.optimizer.zero_grad()
            loss.backward()
            if self.grad_clip_norm is not None:
                torch.nn.utils.clip_grad_norm_(self._params, self.grad_clip_norm, foreach=True)
            self.optimizer.step()
        return loss, terms

    def _compiled_step(self, batch: tuple, kwargs: dict) -> tuple[Tensor, dict[str, Tensor]]:
        if self._trained is None:
            self._trained = self._reached_parameters(batch, kwargs)
        if self._tensors is None or self._tensors_of is not self.optimizer.state:
            self._tensors, self._tensors_of = self._gather_tensors(), self.optimizer.state
        lrs = [torch.tensor(float(group["lr"])) for group in self.optimizer.param_groups]
        return self._compiled_update(*self._tensors, lrs, batch, kwargs)

    def _gather_tensors(self) -> tuple[list[Tensor], list[Tensor], list[Tensor], list[Tensor]]:
        """The trained parameters (detached views) and their Adam state, created as ``torch.optim.Adam``
        would at its first step if missing. Gathered again when the optimiser's state is replaced
        (``load_state_dict``)."""
        params, exp_avgs, exp_avg_sqs, steps = [], [], [], []
        for i in self._trained:
            param = self._params[i]
            if not self.optimizer.state[param]:
                self.optimizer.state[param] = _initial_state(param, self.optimizer.defaults)
            state = self.optimizer.state[param]
            params.append(param.detach())
            exp_avgs.append(state["exp_avg"])
            exp_avg_sqs.append(state["exp_avg_sq"])
            steps.append(state["step"])
        return params, exp_avgs, exp_avg_sqs, steps

    def _reached_parameters(self, batch: tuple, kwargs: dict) -> list[int]:
        """Indices of the parameters the loss reaches: autograd leaves the others without a gradient and
        Adam skips them (no moment decay, no step count), where ``torch.func`` would give them zeros."""
        loss, _ = self.loss_fn(self.module, *batch, **kwargs)
        grads = torch.autograd.grad(loss, self._params, allow_unused=True)
        return [i for i, grad in enumerate(grads) if grad is not None]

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
        """The whole step on the trained parameters, written into them and their optimiser state."""
        names = [self._names[i] for i in self._trained]

        def loss(named: dict[str, Tensor]) -> tuple[Tensor, dict[str, Tensor]]:
            return functional_call(self._loss_module, named, batch, kwargs)

        grads, (value, terms) = grad_and_value(loss, has_aux=True)(dict(zip(names, params, strict=True)))
        grads = [grads[name] for name in names]
        if self.grad_clip_norm is not None:
            total = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads]))
            scale = (self.grad_clip_norm / (total + 1e-6)).clamp(max=1.0)
            grads = [g * scale for g in grads]
        finite = torch.isfinite(value)
        for i, param, grad, exp_avg, exp_avg_sq, step in zip(
            self._trained, params, grads, exp_avgs, exp_avg_sqs, steps, strict=True
        ):
            group = self._groups[i]
            new = _adam(param, grad, exp_avg, exp_avg_sq, step + 1, lrs[group], **self._hyper[group])
            for old, updated in zip((param, exp_avg, exp_avg_sq, step), new, strict=True):
                old.copy_(torch.where(finite, updated, old))
        return value, terms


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
    lr: Tensor,
    betas: tuple[float, float],
    eps: float,
    weight_decay: float,
    decoupled_weight_decay: bool,
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """``torch.optim.Adam``'s update of one parameter, out of place: (param, exp_avg, exp_avg_sq, step),
    for the step count after this step."""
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
    bias_correction1 = -torch.expm1(step * math.log(beta1))
    bias_correction2_sqrt = (-torch.expm1(step * math.log(beta2))).sqrt()
    denom = exp_avg_sq.sqrt() / bias_correction2_sqrt + eps
    return param - (lr / bias_correction1) * exp_avg / denom, exp_avg, exp_avg_sq, step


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
