"""The paper's regression baselines (Table I): BC-ConvMLP and ViNT with a relative-target goal.

Both regress the normalised (B, h, 4) trajectory directly (MSE on the normalised labels, masked by
WAYPOINTS_MASK) and share ViDEN's policy API; ``predict`` ignores ``num_steps`` / ``noise`` and returns
the trajectory with (cos, sin) renormalised to unit length.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from viden import keys
from viden.data.normalize import Normalizer
from viden.models.efficientnet import EfficientNet
from viden.models.encoders import MLP, masked_mse, training_goal_mask

ACTION_DIM = 4


def _check_common(cfg) -> None:
    name = type(cfg).__name__
    cfg.image_size = tuple(int(v) for v in cfg.image_size)
    if cfg.context < 0 or cfg.horizon < 1:
        raise ValueError(f"{name}: context must be >= 0 and horizon >= 1, got {cfg.context}, {cfg.horizon}")
    if len(cfg.image_size) != 2 or min(cfg.image_size) < 8:
        raise ValueError(f"{name}.image_size must be (H, W) with both >= 8, got {cfg.image_size}")
    if cfg.width_mult <= 0 or cfg.depth_mult <= 0:
        raise ValueError(f"{name}: width_mult and depth_mult must be > 0, got {cfg.width_mult}, {cfg.depth_mult}")
    if cfg.target_scale <= 0:
        raise ValueError(f"{name}.target_scale must be > 0 metres, got {cfg.target_scale}")


@dataclass
class BCConvMLPConfig:
    """BC-ConvMLP hyper-parameters.

    Attributes:
        context, horizon, image_size: as in ``VidenConfig``.
        width_mult, depth_mult: EfficientNet multipliers (1.0 = B0).
        pretrained_path: optional local EfficientNet state dict.
        target_dim: size of the target MLP's output.
        hidden: hidden sizes of the regression MLP.
        dropout: dropout in the regression MLP.
        target_scale: metres; targets are divided by it.
    """

    context: int = 4
    horizon: int = 32
    image_size: tuple[int, int] = (96, 96)
    width_mult: float = 1.0
    depth_mult: float = 1.0
    pretrained_path: str | None = None
    target_dim: int = 64
    hidden: tuple[int, ...] = (512, 256)
    dropout: float = 0.1
    target_scale: float = 5.0

    def __post_init__(self):
        _check_common(self)
        self.hidden = tuple(int(v) for v in self.hidden)


@dataclass
class ViNTRelativeConfig:
    """ViNT-relative hyper-parameters.

    Attributes:
        context, horizon, image_size: as in ``VidenConfig``.
        width_mult, depth_mult, pretrained_path: EfficientNet encoder of each frame.
        token_dim, n_layers, n_heads, dropout: transformer encoder.
        hidden: hidden sizes of the regression MLP over the flattened output tokens.
        goal_mask_prob: probability of hiding the goal in training (ViNT itself: 0).
        target_scale: metres; goals are divided by it.
    """

    context: int = 4
    horizon: int = 32
    image_size: tuple[int, int] = (96, 96)
    width_mult: float = 1.0
    depth_mult: float = 1.0
    pretrained_path: str | None = None
    token_dim: int = 256
    n_layers: int = 4
    n_heads: int = 4
    dropout: float = 0.1
    hidden: tuple[int, ...] = (256, 128)
    goal_mask_prob: float = 0.0
    target_scale: float = 5.0

    def __post_init__(self):
        _check_common(self)
        self.hidden = tuple(int(v) for v in self.hidden)
        if self.token_dim % self.n_heads:
            raise ValueError(
                f"ViNTRelativeConfig.token_dim={self.token_dim} must be divisible by n_heads={self.n_heads}"
            )
        if not 0.0 <= self.goal_mask_prob <= 1.0:
            raise ValueError(f"ViNTRelativeConfig.goal_mask_prob must be in [0, 1], got {self.goal_mask_prob}")


class RegressionPolicy(nn.Module):
    """Shared policy API of the regression baselines; subclasses implement ``forward(obs, goal_mask)``."""

    config: BCConvMLPConfig | ViNTRelativeConfig
    goal_mask_prob = 0.0

    def __init__(self, normalizer: Normalizer | None):
        super().__init__()
        self.normalizer = normalizer if normalizer is not None else Normalizer()

    def set_normalizer(self, normalizer: Normalizer) -> None:
        """Copies a fitted normaliser's statistics into the policy's own."""
        self.normalizer.load_state_dict(normalizer.state_dict())

    def forward(self, obs: dict[str, Tensor], goal_mask: Tensor) -> Tensor:  # -> (B, h, 4) raw
        raise NotImplementedError

    def compute_loss(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """MSE between the regressed and the normalised label trajectory. Returns {"loss": scalar}."""
        actions = self.normalizer.normalize(batch[keys.WAYPOINTS])  # (B, h, 4)
        goal_mask = training_goal_mask(batch[keys.GOAL_MASK], self.goal_mask_prob, self.training)
        return {"loss": masked_mse(self(batch, goal_mask), actions, batch[keys.WAYPOINTS_MASK])}

    @torch.no_grad()
    def predict(self, obs: dict[str, Tensor], num_steps: int | None = None, noise: Tensor | None = None) -> Tensor:
        """(B, h, 4) normalised actions with unit (cos, sin); ``num_steps`` and ``noise`` are ignored."""
        out = self(obs, obs[keys.GOAL_MASK] > 0.5)
        cs = out[..., 2:] / out[..., 2:].norm(dim=-1, keepdim=True).clamp_min(1e-6)
        return torch.cat([out[..., :2], cs], dim=-1)


class BCConvMLP(RegressionPolicy):
    """EfficientNet over the stacked depth context + target MLP -> MLP regressing the trajectory.

    No goal input (the paper notes BC-ConvMLP lacks goal-conditioned input): the goal mask is unused.
    """

    def __init__(self, config: BCConvMLPConfig, normalizer: Normalizer | None = None):
        super().__init__(normalizer)
        self.config = cfg = config
        n = cfg.context + 1
        self.encoder = EfficientNet(n, None, cfg.width_mult, cfg.depth_mult, pretrained_path=cfg.pretrained_path)
        self.target_mlp = MLP((3 * n, cfg.target_dim, cfg.target_dim))
        self.head = MLP((self.encoder.out_dim + cfg.target_dim, *cfg.hidden, cfg.horizon * ACTION_DIM), cfg.dropout)

    def forward(self, obs: dict[str, Tensor], goal_mask: Tensor) -> Tensor:
        depth = obs[keys.DEPTH].flatten(1, 2)  # (B, C+1, H, W): frames as channels
        seen = obs[keys.TARGET_SEEN][..., None]  # (B, C+1, 1)
        t_in = torch.cat([obs[keys.TARGET] * seen / self.config.target_scale, seen], dim=-1).flatten(1)  # (B, 3(C+1))
        feat = torch.cat([self.encoder(depth), self.target_mlp(t_in)], dim=-1)
        return self.head(feat).reshape(-1, self.config.horizon, ACTION_DIM)


class ViNTRelative(RegressionPolicy):
    """ViNT-style policy whose goal image is replaced by the relative target position.

    EfficientNet per context frame -> observation tokens; goal token = MLP of the intermediate goal
    (masked when unavailable, as in ViDEN); transformer encoder; the output tokens (a masked goal's
    zeroed) are flattened and an MLP regresses the trajectory.
    """

    def __init__(self, config: ViNTRelativeConfig, normalizer: Normalizer | None = None):
        super().__init__(normalizer)
        self.config = cfg = config
        self.goal_mask_prob = cfg.goal_mask_prob
        d, n_tokens = cfg.token_dim, cfg.context + 2
        self.encoder = EfficientNet(1, None, cfg.width_mult, cfg.depth_mult, pretrained_path=cfg.pretrained_path)
        self.obs_proj = nn.Linear(self.encoder.out_dim, d)
        self.goal_mlp = MLP((2, d, d))
        self.pos_embed = nn.Parameter(torch.randn(1, n_tokens, d) * 0.02)
        layer = nn.TransformerEncoderLayer(
            d, cfg.n_heads, 4 * d, cfg.dropout, activation="gelu", batch_first=True, norm_first=True
        )
        self.transformer = nn.TransformerEncoder(layer, cfg.n_layers, norm=nn.LayerNorm(d), enable_nested_tensor=False)
        self.head = MLP((n_tokens * d, *cfg.hidden, cfg.horizon * ACTION_DIM), cfg.dropout)
        self.register_buffer("frame_pad", torch.zeros(1, cfg.context + 1, dtype=torch.bool), persistent=False)

    def forward(self, obs: dict[str, Tensor], goal_mask: Tensor) -> Tensor:
        depth = obs[keys.DEPTH]  # (B, C+1, 1, H, W)
        b, n = depth.shape[:2]
        frames = self.obs_proj(self.encoder(depth.flatten(0, 1))).reshape(b, n, -1)  # (B, C+1, D)
        goal = self.goal_mlp(obs[keys.GOAL] / self.config.target_scale)[:, None]  # (B, 1, D)
        tokens = torch.cat([frames, goal], dim=1) + self.pos_embed  # (B, C+2, D)
        pad = torch.cat([self.frame_pad.expand(b, -1), goal_mask.bool()[:, None]], dim=1)  # (B, C+2)
        out = self.transformer(tokens, src_key_padding_mask=pad) * (~pad)[..., None]
        return self.head(out.flatten(1)).reshape(b, self.config.horizon, ACTION_DIM)
