"""Co-GAIL co-policy (Wang et al., "Co-GAIL: Learning Diverse Strategies for Human-Robot Collaboration").

One Gaussian policy over the joint action ``[a_H; a_R]`` reads a K-frame state history and a latent strategy
code z; the strategy recognition net ψ infers z from the history and the human's action. The adversarial
part of the objective (discriminator reward, PPO, L_z) lives in ``cogail_lerobot.gail``; this module holds
the networks and the offline part (behaviour cloning and L_a), which is what ``lerobot-train`` optimises.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Iterator

import torch
import torch.nn.functional as F  # noqa: N812
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn
from torch.distributions import Normal

from cogail_lerobot.data.schema import STRATEGY_LABEL
from cogail_lerobot.envs.history import history_windows
from cogail_lerobot.lerobot_compat import NamedWeightFileErrors
from cogail_lerobot.policies.cogail.configuration_cogail import OBS_HUMAN_ACTION, CogailConfig

logger = logging.getLogger(__name__)

OBS_STATE_IS_PAD = OBS_STATE + "_is_pad"


class CogailPolicy(NamedWeightFileErrors, PreTrainedPolicy):
    """Co-GAIL co-policy: actor, critic, state-independent log-std and strategy recognition net ψ."""

    config_class = CogailConfig
    name = "cogail"

    def __init__(self, config: CogailConfig, **kwargs):
        """
        Args:
            config: Policy configuration; its input/output features must be set (``make_policy`` does it).
            kwargs: ``dataset_stats`` / ``dataset_meta`` as passed by ``make_policy``; the action stats set
                the initial standard deviation where ``config.std_from_data`` asks for it.
        """
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.model = self._build_model()
        stats = kwargs.get("dataset_stats") or {}
        if ACTION in stats:
            self.model.init_log_std(config, _stat(stats, ACTION, "std"))
        if OBS_STATE in stats and ACTION in stats:
            self.model.set_data_stats(
                *(_stat(stats, key, name) for key in (OBS_STATE, ACTION) for name in ("mean", "std"))
            )
        self._z_generator = torch.Generator()
        self._unstick_generator = torch.Generator()
        seed = config.z_seed if config.z_seed is not None else int(torch.randint(2**62, ()).item())
        self.set_z_seed(seed)
        self._logged_offline_objective = False
        self.reset()

    def _build_model(self) -> CogailModel:
        return CogailModel(self.config)

    def get_optim_params(self) -> Iterator[nn.Parameter]:
        return self.parameters()

    def reset(self) -> None:
        """Start a new episode: clear the online history and draw a new z at the next call."""
        self._history: deque[Tensor] = deque(maxlen=self.config.history)
        self._z: Tensor | None = None
        self.last_codes: Tensor | None = None
        """(B, d) code the last action was chosen for: ψ's (``z_mode="infer"``) or the episode's z."""

    def set_z_seed(self, seed: int) -> None:
        """Reseed the generators that draw the per-episode z of ``z_mode="prior"`` and the unstick noise."""
        self._z_generator.manual_seed(seed)
        self._unstick_generator.manual_seed(seed + 1)

    def distribution(self, obs: Tensor, z: Tensor) -> Normal:
        """Per-dimension Gaussian over the joint action (sum ``log_prob`` over the last dim for the joint)."""
        mean = self.model.actor(obs, z)
        # Argument validation costs more than the arithmetic at these sizes; the inputs come from the actor.
        return Normal(mean, self.model.log_std.exp().expand_as(mean), validate_args=False)

    def history_from_batch(self, batch: dict[str, Tensor]) -> Tensor:
        """The flattened (B, K*S) history the networks read, oldest frame first.

        ``observation.state`` of shape (B, K, S) is a dataset window (the config's delta indices): frames
        flagged in ``observation.state_is_pad`` lie before the episode start and become zeros, as in the
        original's zero-padded history. Shape (B, S) is one new frame: it is appended to the policy's own
        online history (cleared by ``reset()``), which is zero-padded the same way, so both paths give the
        same input for the same episode prefix.
        """
        k, s = self.config.history, self.config.state_dim
        state = _checked(batch, OBS_STATE)
        if state.ndim == 3 and state.shape[1:] == (k, s):
            pad = batch.get(OBS_STATE_IS_PAD)
            if pad is not None:
                state = state.masked_fill(pad.to(torch.bool).unsqueeze(-1), 0.0)
            return state.flatten(1).to(self.model.log_std.dtype)
        if state.ndim == 2 and state.shape[1] == s:
            return self._push_frame(state.to(self.model.log_std.dtype))
        raise ValueError(
            f"batch['{OBS_STATE}'] has shape {tuple(state.shape)}, but this {self.name} policy reads "
            f"(B, {k}, {s}) dataset windows (history={k}, state_dim={s}) or single frames (B, {s}). Load "
            f"datasets with the policy's observation_delta_indices, and check that the dataset's state "
            f"matches the one the policy was built for."
        )

    def _push_frame(self, state: Tensor) -> Tensor:
        if self._history and self._history[-1].shape[0] != state.shape[0]:
            raise ValueError(
                f"The batch size changed from {self._history[-1].shape[0]} to {state.shape[0]} within an "
                f"episode; call policy.reset() when the environments reset."
            )
        # A copy: callers may hand in a view of a buffer they overwrite on the next step.
        self._history.append(state.clone())
        # The episode's last (up to K) frames, each row's consecutive: frame j of a row is frame j of the
        # window's episode, and the window zeroes whatever lies before the first.
        batch, seen = state.shape[0], len(self._history)
        frames = torch.stack(list(self._history), dim=1).flatten(0, 1)
        frame_index = torch.arange(seen, device=state.device).repeat(batch)
        rows = torch.arange(batch, device=state.device) * seen + seen - 1
        windows, _ = history_windows(frames, self.config.history, frame_index, rows)
        return windows.flatten(1)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        """The policy mean for the current step.

        ``z_mode="prior"``: the full joint action (B, A) for a z drawn once per episode from U(-1, 1).
        ``z_mode="infer"``: the robot half (B, A - A_H), with z = ψ(history, ``observation.human_action``).
        """
        if self.training:  # eval() walks every submodule; on every step it cost ~20% of an evaluation
            self.eval()
            self.model.check_data_stats()
        obs = self.history_from_batch(batch)
        if self.config.z_mode == "infer":
            self.last_codes = self._inferred_z(batch, obs)
            robot = slice(self.config.human_action_dim, None)
            return self._played(obs, self.model.actor(obs, self.last_codes)[:, robot], robot)
        if self._z is None:
            self._z = uniform_codes(obs.shape[0], self.config.latent_dim, obs, self._z_generator)
        elif self._z.shape[0] != obs.shape[0]:
            raise ValueError(
                f"The batch size changed from {self._z.shape[0]} to {obs.shape[0]} within an episode; call "
                f"policy.reset() when the environments reset."
            )
        self.last_codes = self._z
        return self._played(obs, self.model.actor(obs, self._z), slice(None))

    def _played(self, obs: Tensor, action: Tensor, dims: slice) -> Tensor:
        """The mean ``action`` over the action dimensions ``dims`` as ``select_action`` plays it: the robot's
        moves times ``action_gain``, plus ``unstick_noise`` learned standard deviations of noise in the rows
        whose newest frame repeats one of the ``unstick_lookback`` before it (a frozen game, or a loop, that
        the mean alone would never leave)."""
        if self.config.action_gain != 1.0:
            action = action * self._gains(action)[dims]
        scale = self.config.unstick_noise
        if not scale:
            return action
        frames, back = obs.unflatten(1, (-1, self.config.state_dim)), self.config.unstick_lookback
        repeated = (frames[:, -back - 1 : -1] == frames[:, -1:]).all(dim=2).any(dim=1, keepdim=True)
        noise = torch.randn(action.shape, generator=self._unstick_generator).to(action)
        return action + repeated * scale * self.model.log_std[dims].exp() * noise

    def _gains(self, like: Tensor) -> Tensor:
        """(A,) factor of each joint action dimension: ``action_gain`` for the robot's moves, 1 for the
        human half and the gripper commands."""
        gains = like.new_ones(self.config.action_dim)
        gains[self.config.human_action_dim :] = self.config.action_gain
        gains[list(self.config.gripper_dims)] = 1.0
        return gains

    def fix_codes(self, z: Tensor) -> None:
        """Act for these (B, d) codes in ``z_mode="prior"`` until ``reset()``, instead of drawing them (a
        protocol's own codes: a grid, or draws it seeds itself)."""
        self._z = z

    def infer_codes(self, obs: Tensor, human: Tensor) -> Tensor:
        """ψ's (B, d) codes for (B, K*S) histories and the human's (B, A_H) moves of the step; (B, 0) for a
        policy without ψ."""
        if self.model.psi is None:
            return obs.new_zeros(obs.shape[0], 0)
        return self.model.psi(obs, human.to(obs.dtype))

    @property
    def recognises_codes(self) -> bool:
        """Whether the policy can tell the code of a frame (``frame_codes``): ψ, or a baseline's own net."""
        return self.model.psi is not None

    def frame_codes(self, obs: Tensor, actions: Tensor) -> Tensor:
        """(B, d) codes the policy recognises in (B, K*S) histories whose (B, A) joint actions are known
        (demonstrations, recorded episodes): ψ's, which reads the human half."""
        return self.infer_codes(obs, actions[:, : self.config.human_action_dim])

    def code_reward(self, obs: Tensor, z: Tensor, actions: Tensor) -> Tensor | None:
        """(B,) reward added to the discriminator's score of rollout samples; None: Co-GAIL's reward is
        the discriminator's alone (its code enters through L_z)."""
        return None

    def rollout_code_terms(self, obs: Tensor, z: Tensor, actions: Tensor) -> dict[str, tuple[float, Tensor]]:
        """(weight, value) of further loss terms on a rollout minibatch (a baseline's code posterior);
        none for Co-GAIL."""
        return {}

    def _inferred_z(self, batch: dict[str, Tensor], obs: Tensor) -> Tensor:
        if self.model.psi is None:
            return obs.new_zeros(obs.shape[0], 0)
        return self.infer_codes(obs, self._partner_action(batch, obs))

    def _partner_action(self, batch: dict[str, Tensor], obs: Tensor) -> Tensor:
        """The partner's (B, A_H) action of the current step, checked."""
        a_h = self.config.human_action_dim
        if OBS_HUMAN_ACTION not in batch:
            raise ValueError(
                f"z_mode='infer' needs batch['{OBS_HUMAN_ACTION}'] of shape (B, {a_h}): the human partner's "
                f"action of the current step, from which z is inferred. Provide it (e.g. from a replayed "
                f"demo) or use z_mode='prior' for self-play."
            )
        human = _checked(batch, OBS_HUMAN_ACTION)
        if tuple(human.shape) != (obs.shape[0], a_h):
            raise ValueError(
                f"batch['{OBS_HUMAN_ACTION}'] has shape {tuple(human.shape)}; expected ({obs.shape[0]}, "
                f"{a_h}), the human half of the policy's {self.config.action_dim}-D joint action."
            )
        return human

    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        raise NotImplementedError(f"{self.name} predicts one action per step; use select_action.")

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """The offline part of the objective on a dataset batch (what lerobot-train optimises)."""
        state = batch.get(OBS_STATE)
        if state is not None and state.ndim != 3:
            raise ValueError(
                f"forward() needs dataset windows batch['{OBS_STATE}'] of shape (B, {self.config.history}, "
                f"{self.config.state_dim}), got {tuple(state.shape)}: load the dataset with the policy's "
                f"observation_delta_indices (lerobot-train does)."
            )
        obs = self.history_from_batch(batch)
        actions = _checked(batch, ACTION)
        if tuple(actions.shape) != (obs.shape[0], self.config.action_dim):
            raise ValueError(
                f"batch['{ACTION}'] has shape {tuple(actions.shape)}; this policy predicts "
                f"({obs.shape[0]}, {self.config.action_dim}) joint actions."
            )
        loss, info = self.offline_losses(obs, actions.to(obs.dtype), batch.get(STRATEGY_LABEL))
        if self.config.uses_gail and not self._logged_offline_objective:
            self._logged_offline_objective = True
            terms = ", ".join(key for key in info if key != "loss")
            logger.warning(
                "%s: forward() trains the offline part of the objective only (%s); the adversarial part "
                "(discriminator reward and PPO updates) runs in `cogail train`.",
                self.name,
                terms,
            )
        return loss, info

    def offline_losses(
        self,
        obs: Tensor,
        actions: Tensor,
        labels: Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> tuple[Tensor, dict[str, float]]:
        """Weighted sum of the offline loss terms on expert samples, and each unweighted term for logging.

        Args:
            obs: (B, K*S) flattened histories.
            actions: (B, A) expert joint actions.
            labels: (B,) or (B, 1) strategy labels; read only by types with a strategy classifier.
            generator: Draws the behaviour-cloning z ~ U(-1, 1); None uses torch's global RNG.
        """
        self.model.check_data_stats()
        terms = self._loss_terms(obs, actions, labels, generator)
        loss = sum((weight * value for weight, value in terms.values()), obs.new_zeros(()))
        return loss, {"loss": loss.item(), **{name: value.item() for name, (_, value) in terms.items()}}

    def _loss_terms(
        self, obs: Tensor, actions: Tensor, labels: Tensor | None, generator: torch.Generator | None
    ) -> dict[str, tuple[float, Tensor]]:
        """(weight, unweighted value) of each offline term, by the name it is logged under.

        A term whose weight is 0 is left out: it would train nothing, so its value would mean nothing.
        ψ's codes of the expert samples are computed once and shared by the terms that read them.
        """
        terms = {}
        codes = self._expert_codes(obs, actions) if self._reads_expert_codes else None
        if self.config.bc_weight:
            if self.config.bc_code == "psi":
                z = codes
            else:
                z = uniform_codes(obs.shape[0], self.config.latent_dim, obs, generator)
            terms["bc_loss"] = (
                self.config.bc_weight,
                self.model.cloning_error(self.model.actor(obs, z), actions),
            )
        if self.model.psi is not None and self.config.lambda_a:
            terms["la_loss"] = (
                self.config.lambda_a,
                self.model.human_reconstruction_error(obs, actions, codes),
            )
        return terms | self._code_terms(codes, labels, obs.shape[0])

    @property
    def _reads_expert_codes(self) -> bool:
        """Whether an offline term reads ψ's codes of the expert samples."""
        config = self.config
        clones_with_codes = config.bc_weight and config.bc_code == "psi"
        return self.model.psi is not None and bool(clones_with_codes or config.lambda_a)

    def _expert_codes(self, obs: Tensor, actions: Tensor) -> Tensor:
        return self.model.psi(obs, actions[:, : self.config.human_action_dim])

    def _code_terms(
        self, codes: Tensor | None, labels: Tensor | None, batch_size: int
    ) -> dict[str, tuple[float, Tensor]]:
        """Further terms on ψ's expert codes (alpha-1's classifier); none for Co-GAIL."""
        return {}


def uniform_codes(n: int, dim: int, like: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """(n, dim) codes from U(-1, 1) on ``like``'s device and dtype, drawn by ``generator`` if given."""
    device = generator.device if generator is not None else like.device
    codes = torch.rand(n, dim, generator=generator, device=device) * 2 - 1
    return codes.to(device=like.device, dtype=like.dtype)


def _stat(stats: dict, key: str, name: str) -> Tensor:
    return torch.as_tensor(stats[key][name], dtype=torch.float32)


def _checked(batch: dict[str, Tensor], key: str) -> Tensor:
    """``batch[key]``, after making sure it exists and is finite (a NaN would silently poison training)."""
    if key not in batch:
        raise ValueError(f"The batch has no `{key}`; it has {sorted(batch)}.")
    value = batch[key]
    finite = torch.isfinite(value)
    if not finite.all():
        where = tuple((~finite).nonzero()[0].tolist())
        raise ValueError(
            f"batch['{key}'] (shape {tuple(value.shape)}) contains NaN or inf, first at index {where}; "
            "fix the dataset or environment that produced it."
        )
    return value


class CogailModel(nn.Module):
    """The networks of the co-policy; every one of them reads the flattened history ``obs`` (B, K*S)."""

    def __init__(self, config: CogailConfig):
        super().__init__()
        self.human_action_dim = config.human_action_dim
        self.history = config.history
        obs_dim = config.history * config.state_dim
        norm = config.state_norm_from_data
        self.actor = ConcatMLP(
            obs_dim + config.latent_dim, config.actor_hidden, config.action_dim, nn.Tanh, standardize=norm
        )
        if config.gripper_dims:
            self.actor.net.append(SquashDims(config.action_dim, config.gripper_dims))
        self.critic = ConcatMLP(
            obs_dim + config.latent_dim,
            config.critic_hidden,
            1,
            nn.Tanh,
            head_gain=math.sqrt(2),
            standardize=norm,
        )
        self.action_scale = Standardize(config.action_dim) if config.bc_norm_from_data else None
        """The dataset's action std that ``cloning_error`` measures each dimension in."""
        self.log_std = nn.Parameter(torch.full((config.action_dim,), float(config.log_std_init)))
        self.init_log_std(config)
        self.psi: ConcatMLP | None = None
        if config.has_psi:
            self.psi = ConcatMLP(
                obs_dim + config.human_action_dim,
                (config.psi_hidden, config.psi_hidden),
                config.latent_dim,
                nn.ReLU,
                head_gain=math.sqrt(2),
                out_activation=nn.Tanh,
                standardize=norm,
            )

    @torch.no_grad()
    def set_data_stats(
        self, state_mean: Tensor, state_std: Tensor, action_mean: Tensor, action_std: Tensor
    ) -> None:
        """Give the input standardisations and the cloning scale the dataset's per-column statistics."""
        state_mean, state_std = (
            state_mean.repeat(self.history),
            state_std.clamp_min(STATE_STD_FLOOR).repeat(self.history),
        )
        for net, extra in (
            (self.actor, None),
            (self.critic, None),
            (self.psi, slice(None, self.human_action_dim)),
        ):
            if net is None or net.input_norm is None:
                continue
            tail = net.input_norm.mean.shape[0] - state_mean.shape[0]
            if extra is None:  # the code z, already in [-1, 1]
                mean, std = state_mean.new_zeros(tail), state_std.new_ones(tail)
            else:
                mean, std = action_mean[extra], action_std[extra].clamp_min(MIN_STD)
            net.input_norm.set(torch.cat([state_mean, mean]), torch.cat([state_std, std]))
        if self.action_scale is not None:
            self.action_scale.set(action_mean, action_std.clamp_min(MIN_STD))

    def check_data_stats(self) -> None:
        """Refuse to run networks whose data statistics were never set (they would return NaN)."""
        scales = [m for m in self.modules() if isinstance(m, Standardize)]
        if not all(m.ready for m in scales):
            raise ValueError(
                "This policy standardises with its dataset's statistics (`state_norm_from_data` or "
                "`bc_norm_from_data`), but has none: build it with make_policy(config, ds_meta=dataset.meta) "
                "(cogail train does) or from a checkpoint saved with them."
            )

    def cloning_error(self, mean: Tensor, actions: Tensor) -> Tensor:
        """Behaviour-cloning MSE of the mean to the expert actions, in the dataset's std per dimension
        where ``bc_norm_from_data`` asks for it, else in raw action units."""
        if self.action_scale is None:
            return F.mse_loss(mean, actions)
        return ((mean - actions) / self.action_scale.std).square().mean()

    @torch.no_grad()
    def init_log_std(self, config: CogailConfig, action_std: Tensor | None = None) -> None:
        """The initial log standard deviation: ``log_std_init``, or ``std_from_data`` times the dataset's
        ``action_std`` (A,) where both are given, with the gripper dimensions at ``gripper_std``."""
        std = torch.full_like(self.log_std, math.exp(config.log_std_init))
        if config.std_from_data is not None and action_std is not None:
            if action_std.shape != std.shape:
                raise ValueError(
                    f"The dataset's action std has shape {tuple(action_std.shape)}, the policy's action "
                    f"{tuple(std.shape)}; build the policy from the dataset it trains on."
                )
            std = (config.std_from_data * action_std).clamp_min(MIN_STD)
        std[list(config.gripper_dims)] = config.gripper_std
        self.log_std.copy_(std.log())

    def human_reconstruction_error(self, obs: Tensor, actions: Tensor, codes: Tensor | None = None) -> Tensor:
        """Unweighted L_a: mean ‖a_H − μ_H(obs, ψ(obs, a_H))‖₂ over expert samples (plain, not squared).

        ``codes`` are ψ(obs, a_H) when the caller has them already (alpha-1's classifier reads them too).
        """
        human = actions[:, : self.human_action_dim]
        mean = self.actor(obs, self.psi(obs, human) if codes is None else codes)
        return torch.linalg.vector_norm(human - mean[:, : self.human_action_dim], dim=1).mean()


MIN_STD = 1e-3
"""Floor of an action std taken from data (a dimension the expert never moves)."""
STATE_STD_FLOOR = 1e-2
"""Floor of a state column's std in the input standardisation: a column the demos barely vary (a
centimetre) is not blown up into large inputs where a rollout does vary it."""


class Standardize(nn.Module):
    """``(x - mean) / std`` per column, with statistics kept in the checkpoint (inf until set)."""

    def __init__(self, size: int):
        super().__init__()
        self.register_buffer("mean", torch.full((size,), torch.inf))
        self.register_buffer("std", torch.full((size,), torch.inf))

    def set(self, mean: Tensor, std: Tensor) -> None:
        if mean.shape != self.mean.shape or std.shape != self.std.shape:
            raise ValueError(
                f"Statistics of shape {tuple(mean.shape)} / {tuple(std.shape)} for {self.mean.shape[0]} "
                "columns; build the policy from the dataset it trains on."
            )
        self.mean.copy_(mean)
        self.std.copy_(std)

    @property
    def ready(self) -> bool:
        return bool(torch.isfinite(self.mean).all() and torch.isfinite(self.std).all())

    def forward(self, x: Tensor) -> Tensor:
        return (x - self.mean) / self.std


class SquashDims(nn.Module):
    """Tanh on some dimensions of the last axis (bounded commands), identity on the others."""

    def __init__(self, size: int, dims: tuple[int, ...]):
        super().__init__()
        mask = torch.zeros(size, dtype=torch.bool)
        mask[list(dims)] = True
        self.register_buffer("mask", mask, persistent=False)

    def forward(self, x: Tensor) -> Tensor:
        return torch.where(self.mask, torch.tanh(x), x)


class ConcatMLP(nn.Module):
    """MLP over the concatenation of its inputs, orthogonally initialised as in the original code.

    Hidden layers get gain √2, the head ``head_gain`` (1 for the action mean, as its Gaussian head has);
    biases start at zero. With ``standardize`` the input is first standardised (``Standardize``).
    """

    def __init__(
        self,
        in_dim: int,
        hidden: tuple[int, ...],
        out_dim: int,
        activation: type[nn.Module],
        head_gain: float = 1.0,
        out_activation: type[nn.Module] | None = None,
        standardize: bool = False,
    ):
        super().__init__()
        self.input_norm = Standardize(in_dim) if standardize else None
        layers: list[nn.Module] = []
        for width in hidden:
            layers += [_orthogonal(nn.Linear(in_dim, width), math.sqrt(2)), activation()]
            in_dim = width
        layers.append(_orthogonal(nn.Linear(in_dim, out_dim), head_gain))
        if out_activation is not None:
            layers.append(out_activation())
        self.net = nn.Sequential(*layers)

    def forward(self, *inputs: Tensor) -> Tensor:
        x = torch.cat(inputs, dim=-1)
        return self.net(x if self.input_norm is None else self.input_norm(x))


def _orthogonal(layer: nn.Linear, gain: float) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.zeros_(layer.bias)
    return layer
