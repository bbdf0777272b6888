"""ViDEN: the paper's diffusion navigation policy (section II-E/F), as a plain ``nn.Module``.

Per context frame, a 4-layer CNN encodes the depth image and an MLP the target position (with its seen
flag); a fusion MLP turns both into one token. A separate MLP encodes the intermediate goal into a goal
token, and the last detection (its depth and target, through the same CNN / target / fusion path, plus
an age embedding) gives a memory token. With learned positional embeddings the C + 3 tokens

    [frame_0 .. frame_C (current last), memory, goal]

go through a 4-layer transformer encoder with a key-padding mask (goal hidden when m = 1, memory hidden
when there is none); the mean of the unmasked outputs is z_t, which conditions a 1-D U-Net noise
predictor over the (B, h, 4) normalised trajectory. Training: epsilon prediction with DDPM noise
(K = 100); inference: DDIM with a few steps (5 at deployment).

Variants are configurations of this class (``conf/model/*.yaml``):

- ``viden``: memory, p_m = 0.7, 50 % target dropout (kappa = 20 % task-agnostic demos is a data setting).
- ``viden_simplified``: no memory token, p_m = 0.5, no target dropout (and kappa = 0 in the data).
- ``viden_m`` (beyond the paper, ``memory_inputs``): two more tokens from what a robot has, its depth stream and
  odometry: the obstacle memory (the depth's scan points of the last seconds carried by odometry, rasterised
  around the robot and encoded by a small CNN) and the search state (where a search for a target not in memory
  heads); both computed by ``viden.scanmemory``, alike in training windows and in the runner.
- ``viden_no_target`` (``use_target=False``): "trained without target labels" is read as: the policy
  never receives anything derived from the detector, i.e. no per-frame target, no intermediate goal (it is
  placed from the target, so the goal token is always masked) and no memory (a memory *is* a past
  detection). The demonstrations themselves are unchanged, task-centric ones included, so it still imitates
  walks towards the human and can only home in on a person it sees in the depth images; everything else is
  obstacle-avoiding exploration. This is the paper's weakest ViDEN row (80 / 53 / 16 %).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from viden import keys
from viden.data.normalize import Normalizer
from viden.models.diffusion import NoiseSchedule
from viden.models.encoders import MLP, DepthCNN, masked_mse, training_goal_mask
from viden.models.unet1d import ConditionalUnet1D
from viden.scanmemory import MemorySpec

ACTION_DIM = 4  # (dx, dy, cos, sin), see viden.data.normalize


@dataclass
class VidenConfig:
    """ViDEN hyper-parameters; paper-size defaults.

    Attributes:
        context: C, past frames besides the current one (must match the data's window context).
        horizon: h, predicted steps (32).
        image_size: (H, W) of the depth input.
        token_dim: D, size of every token and of z_t.
        cnn_channels: output channels of the four stride-2 conv layers.
        cnn_pool: grid the last conv map is average-pooled to before the linear projection (an axis
            whose map size is not a multiple of it stays at full resolution).
        target_dim: size of the target MLP's output (concatenated with the CNN features).
        n_layers, n_heads, dropout: transformer encoder.
        use_memory: add the memory token (requires ``use_target``).
        use_target: feed targets, goal and memory at all (False = the "without target" ablation).
        goal_mask_prob: p_m, probability of hiding the goal during training.
        target_dropout: probability of hiding the targets of a sample's whole context during training.
        dropout_memory: target dropout also hides the sample's memory token (a memory is a past detection;
            without this the memory still tells where the human is when the targets are dropped).
        target_scale: metres; targets, goals and memory targets are divided by it.
        age_scale: seconds; memory ages are divided by it.
        train_steps: K, DDPM timesteps used for training.
        infer_steps: default DDIM steps of ``predict`` / ``sample``.
        beta_schedule: diffusers beta schedule name.
        clip_sample: clip the predicted x_0 to [-1, 1] in DDIM (the actions live in [-1, 1]).
        prediction_type: "epsilon" (the paper) or "sample" (x_0; see ``viden.models.diffusion.NoiseSchedule``).
        timestep_spacing: DDIM timestep spacing, "leading" or "trailing".
        unet_channels: channels per U-Net level; h must be divisible by 2 ** (levels - 1).
        step_embed_dim: size of the diffusion-timestep embedding.
        unet_kernel: temporal kernel of the U-Net (3: NoMaD's U-Net, built with Diffusion Policy's default).
        unet_groups: GroupNorm groups of the U-Net.
        memory_inputs: ViDEN-M (beyond the paper): the obstacle-memory raster and / or the search state
            (:class:`viden.scanmemory.MemorySpec`), each one more token; None = the paper's inputs.
        raster_channels: output channels of the raster CNN's four stride-2 conv layers.
    """

    context: int = 4
    horizon: int = 32
    image_size: tuple[int, int] = (96, 96)
    token_dim: int = 256
    cnn_channels: tuple[int, ...] = (32, 64, 128, 256)
    cnn_pool: tuple[int, int] = (3, 3)
    target_dim: int = 64
    n_layers: int = 4
    n_heads: int = 4
    dropout: float = 0.1
    use_memory: bool = True
    use_target: bool = True
    goal_mask_prob: float = 0.7
    target_dropout: float = 0.5
    dropout_memory: bool = False
    target_scale: float = 5.0
    age_scale: float = 10.0
    train_steps: int = 100
    infer_steps: int = 5
    beta_schedule: str = "squaredcos_cap_v2"
    clip_sample: bool = True
    prediction_type: str = "epsilon"
    timestep_spacing: str = "leading"
    unet_channels: tuple[int, ...] = (64, 128, 256)
    step_embed_dim: int = 128
    unet_kernel: int = 3
    unet_groups: int = 8
    memory_inputs: MemorySpec | None = None
    raster_channels: tuple[int, ...] = (16, 32, 64, 64)

    def __post_init__(self):
        if isinstance(self.memory_inputs, Mapping):  # a config's or a checkpoint's plain mapping
            self.memory_inputs = MemorySpec(**dict(self.memory_inputs))
        self.raster_channels = tuple(int(v) for v in self.raster_channels)
        # Hydra hands lists; keep tuples so that the config is hashable and prints the same.
        self.image_size = tuple(int(v) for v in self.image_size)
        self.cnn_channels = tuple(int(v) for v in self.cnn_channels)
        self.cnn_pool = tuple(int(v) for v in self.cnn_pool)
        self.unet_channels = tuple(int(v) for v in self.unet_channels)
        name = type(self).__name__
        if self.context < 0:
            raise ValueError(f"{name}.context must be >= 0, got {self.context}")
        if len(self.image_size) != 2 or min(self.image_size) < 8:
            raise ValueError(f"{name}.image_size must be (H, W) with both >= 8, got {self.image_size}")
        if len(self.cnn_channels) != 4:
            raise ValueError(f"{name}.cnn_channels must list the 4 conv layers, got {self.cnn_channels}")
        if self.token_dim % self.n_heads:
            raise ValueError(f"{name}.token_dim={self.token_dim} must be divisible by n_heads={self.n_heads}")
        if self.use_memory and not self.use_target:
            raise ValueError(f"{name}: use_memory=True needs use_target=True (a memory is a past target detection)")
        for field in ("goal_mask_prob", "target_dropout", "dropout"):
            if not 0.0 <= getattr(self, field) <= 1.0:
                raise ValueError(f"{name}.{field} must be a probability in [0, 1], got {getattr(self, field)}")
        if self.target_scale <= 0 or self.age_scale <= 0:
            raise ValueError(
                f"{name}: target_scale and age_scale must be > 0, got {self.target_scale}, {self.age_scale}"
            )
        if not 1 <= self.infer_steps <= self.train_steps:
            raise ValueError(
                f"{name}.infer_steps must be in [1, train_steps={self.train_steps}], got {self.infer_steps}"
            )
        if self.horizon % 2 ** (len(self.unet_channels) - 1):
            raise ValueError(
                f"{name}.horizon={self.horizon} must be divisible by 2 ** (len(unet_channels) - 1) "
                f"= {2 ** (len(self.unet_channels) - 1)}"
            )
        if any(c % self.unet_groups for c in self.unet_channels):
            raise ValueError(
                f"{name}.unet_channels {self.unet_channels} must be multiples of unet_groups={self.unet_groups}"
            )

    @property
    def uses_raster(self) -> bool:
        """Whether the obstacle-memory raster is an input (ViDEN-M)."""
        return self.memory_inputs is not None and self.memory_inputs.raster

    @property
    def uses_search(self) -> bool:
        """Whether the search state is an input (ViDEN-M)."""
        return self.memory_inputs is not None and self.memory_inputs.search

    @property
    def n_tokens(self) -> int:
        """C + 1 frame tokens, the memory token and the goal token (then the raster and search tokens of ViDEN-M)."""
        return self.context + 3 + int(self.uses_raster) + int(self.uses_search)


class ViDEN(nn.Module):
    """The ViDEN policy. See the module docstring; the batch keys are those of :mod:`viden.keys`.

    Args:
        config: hyper-parameters.
        normalizer: the action normaliser fitted on the training split (a default one until
            ``set_normalizer`` is called); a submodule, so its buffers are in ``state_dict``.

    Buffers:
        static_mask: (C + 3,) bool, tokens the configuration always hides (memory / goal when disabled).
    """

    def __init__(self, config: VidenConfig, normalizer: Normalizer | None = None):
        super().__init__()
        self.config = cfg = config
        d = cfg.token_dim
        self.normalizer = normalizer if normalizer is not None else Normalizer()
        self.depth_cnn = DepthCNN(d, cfg.image_size, cfg.cnn_channels, cfg.cnn_pool)
        self.target_mlp = MLP((3, cfg.target_dim, cfg.target_dim)) if cfg.use_target else None
        self.fusion = MLP((d + (cfg.target_dim if cfg.use_target else 0), d, d))
        self.goal_mlp = MLP((2, d, d)) if cfg.use_target else None
        self.age_mlp = MLP((1, d, d)) if cfg.use_memory else None
        grid = cfg.memory_inputs.grid.shape if cfg.uses_raster else None
        self.raster_cnn = DepthCNN(d, grid, cfg.raster_channels, (2, 2)) if grid is not None else None
        self.search_mlp = MLP((3, d, d)) if cfg.uses_search else None
        self.pos_embed = nn.Parameter(torch.randn(1, cfg.n_tokens, d) * 0.02)
        layer = nn.TransformerEncoderLayer(
            d, cfg.n_heads, 4 * d, cfg.dropout, activation="gelu", batch_first=True, norm_first=True
        )
        self.transformer = nn.TransformerEncoder(layer, cfg.n_layers, norm=nn.LayerNorm(d), enable_nested_tensor=False)
        self.unet = ConditionalUnet1D(
            ACTION_DIM, d, cfg.unet_channels, cfg.step_embed_dim, cfg.unet_kernel, cfg.unet_groups
        )
        self.schedule = NoiseSchedule(
            cfg.train_steps, cfg.beta_schedule, cfg.clip_sample, 1.0, cfg.prediction_type, cfg.timestep_spacing
        )
        static = torch.zeros(cfg.n_tokens, dtype=torch.bool)
        static[cfg.context + 1] = not cfg.use_memory
        static[cfg.context + 2] = not cfg.use_target
        self.register_buffer("static_mask", static, persistent=False)

    def set_normalizer(self, normalizer: Normalizer) -> None:
        """Copies a fitted normaliser's statistics into the policy's own (keeps the submodule)."""
        self.normalizer.load_state_dict(normalizer.state_dict())

    # ---- split API (the deploy runner caches encode_frames per frame) ----

    def encode_frames(self, depth: Tensor, target: Tensor, target_seen: Tensor) -> Tensor:
        """Per-frame tokens.

        Args:
            depth: (B, N, 1, H, W) depth / max_depth in [0, 1].
            target: (B, N, 2) metres in each frame's body frame (ignored where unseen).
            target_seen: (B, N) 1 = detected.

        Returns:
            (B, N, D) frame tokens.
        """
        b, n = depth.shape[:2]
        feat = self.depth_cnn(depth.flatten(0, 1))  # (B*N, D)
        if self.target_mlp is not None:
            seen = target_seen.reshape(b * n, 1).to(feat.dtype)
            t_in = torch.cat([target.reshape(b * n, 2) * seen / self.config.target_scale, seen], dim=-1)  # (B*N, 3)
            feat = torch.cat([feat, self.target_mlp(t_in)], dim=-1)
        return self.fusion(feat).reshape(b, n, -1)

    def condition(
        self,
        frame_tokens: Tensor,
        goal: Tensor,
        goal_mask: Tensor,
        memory_depth: Tensor | None = None,
        memory_target: Tensor | None = None,
        memory_age: Tensor | None = None,
        memory_valid: Tensor | None = None,
        scan_raster: Tensor | None = None,
        search: Tensor | None = None,
        search_valid: Tensor | None = None,
    ) -> Tensor:
        """Transformer over [frames, memory, goal (, raster, search)] -> z_t.

        Args:
            frame_tokens: (B, C+1, D) from ``encode_frames``, oldest first.
            goal: (B, 2) intermediate goal, metres, body frame at t.
            goal_mask: (B,) 1 = goal hidden.
            memory_depth: (B, 1, H, W) depth of the last detection (None = no memory).
            memory_target: (B, 2) its target in the body frame at t.
            memory_age: (B,) seconds since it.
            memory_valid: (B,) 1 = a memory exists.
            scan_raster: (B, 1, R, Cr) the obstacle memory (ViDEN-M; None = hidden).
            search: (B, 2) the search point, metres, body frame at t; search_valid: (B,) 1 = searching.

        Returns:
            (B, D) z_t, the mean of the unmasked output tokens.
        """
        cfg = self.config
        b, n, d = frame_tokens.shape
        if n != cfg.context + 1:
            raise ValueError(f"ViDEN.condition: got {n} frame tokens, expected context + 1 = {cfg.context + 1}")
        zeros = frame_tokens.new_zeros(b, d)
        if self.age_mlp is not None and memory_depth is not None:
            mem = self.encode_frames(memory_depth[:, None], memory_target[:, None], memory_valid[:, None])[:, 0]
            mem = mem + self.age_mlp(memory_age[:, None].to(mem.dtype) / cfg.age_scale)  # (B, D)
            mem_pad = memory_valid < 0.5
        else:
            mem, mem_pad = zeros, torch.ones(b, dtype=torch.bool, device=zeros.device)
        g = self.goal_mlp(goal / cfg.target_scale) if self.goal_mlp is not None else zeros  # (B, D)
        extra, extra_pad = [], []
        if self.raster_cnn is not None:
            if scan_raster is None:
                extra.append(zeros)
                extra_pad.append(torch.ones(b, dtype=torch.bool, device=zeros.device))
            else:
                extra.append(self.raster_cnn(scan_raster.to(zeros.dtype)))
                extra_pad.append(torch.zeros(b, dtype=torch.bool, device=zeros.device))
        if self.search_mlp is not None:
            if search is None or search_valid is None:
                extra.append(zeros)
                extra_pad.append(torch.ones(b, dtype=torch.bool, device=zeros.device))
            else:
                valid = search_valid.to(zeros.dtype)[:, None]
                extra.append(self.search_mlp(torch.cat([search * valid / cfg.target_scale, valid], dim=-1)))
                extra_pad.append(search_valid < 0.5)
        tokens = torch.cat([frame_tokens, mem[:, None], g[:, None], *(e[:, None] for e in extra)], dim=1)
        tokens = tokens + self.pos_embed  # (B, n_tokens, D)
        frame_pad = torch.zeros(b, n, dtype=torch.bool, device=zeros.device)
        pads = [frame_pad, mem_pad[:, None], (goal_mask > 0.5)[:, None], *(p[:, None] for p in extra_pad)]
        pad = torch.cat(pads, dim=1) | self.static_mask
        out = self.transformer(tokens, src_key_padding_mask=pad)  # (B, n_tokens, D)
        keep = (~pad).to(out.dtype)[..., None]  # (B, n_tokens, 1); frame tokens are never masked
        return (out * keep).sum(1) / keep.sum(1)

    def step_films(self, num_steps: int | None = None) -> Tensor:
        """(S, F) the U-Net's timestep part of the FiLM features at each of the S DDIM timesteps."""
        ts = [t for t, _ in self.schedule.timesteps(num_steps or self.config.infer_steps)]
        return self.unet.step_film(torch.tensor(ts, device=self.pos_embed.device))

    def sample(
        self, z: Tensor, noise: Tensor, num_steps: int | None = None, step_films: Tensor | None = None
    ) -> Tensor:
        """DDIM (eta = 0) from ``noise`` (B, h, 4) conditioned on z (B, D) -> (B, h, 4) normalised actions.

        The condition's part of the U-Net's FiLM features is computed once, not at every step;
        ``step_films`` ((S, F) from :meth:`step_films`) saves the timestep part too (the exported planner
        holds it as a constant).
        """
        steps = self.schedule.timesteps(num_steps or self.config.infer_steps)
        if step_films is None:
            step_films = self.step_films(len(steps))
        if step_films.shape[0] != len(steps):
            raise ValueError(f"ViDEN.sample: {step_films.shape[0]} step films for {len(steps)} DDIM steps")
        cond = self.unet.cond_film(z)  # (B, F)
        x = noise
        for i, (t, prev) in enumerate(steps):
            x = self.schedule.ddim_step(self.unet.trunk(x, step_films[i] + cond), t, prev, x)
        return x

    # ---- policy API ----

    @torch.no_grad()
    def predict(self, obs: dict[str, Tensor], num_steps: int | None = None, noise: Tensor | None = None) -> Tensor:
        """Samples a trajectory: OBSERVATION_KEYS -> (B, h, 4) normalised actions; deterministic given ``noise``."""
        z = self._condition(obs, obs[keys.TARGET], obs[keys.TARGET_SEEN], obs[keys.GOAL_MASK])
        if noise is None:
            noise = torch.randn(z.shape[0], self.config.horizon, ACTION_DIM, device=z.device, dtype=z.dtype)
        return self.sample(z, noise, num_steps)

    def compute_loss(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """Denoising MSE (the noise or x_0, ``prediction_type``) on the normalised labels (masked by
        WAYPOINTS_MASK); random goal masking
        and target dropout in training mode only. Returns {"loss": scalar}."""
        cfg = self.config
        actions = self.normalizer.normalize(batch[keys.WAYPOINTS])  # (B, h, 4)
        target, seen = batch[keys.TARGET], batch[keys.TARGET_SEEN]
        if self.training and cfg.target_dropout > 0:
            keep = (torch.rand(target.shape[0], device=target.device) >= cfg.target_dropout).to(target.dtype)
            target, seen = target * keep[:, None, None], seen * keep[:, None]
            if cfg.dropout_memory and keys.MEMORY_VALID in batch:  # the memory is a past detection: hide it too
                batch = {**batch, keys.MEMORY_VALID: batch[keys.MEMORY_VALID] * keep}
        goal_mask = training_goal_mask(batch[keys.GOAL_MASK], cfg.goal_mask_prob, self.training).to(target.dtype)
        z = self._condition(batch, target, seen, goal_mask)
        noise = torch.randn_like(actions)
        t = torch.randint(0, cfg.train_steps, (actions.shape[0],), device=actions.device)
        out = self.unet(self.schedule.add_noise(actions, noise, t), t, z)
        return {"loss": masked_mse(out, self.schedule.target(actions, noise), batch[keys.WAYPOINTS_MASK])}

    def _condition(self, obs: dict[str, Tensor], target: Tensor, seen: Tensor, goal_mask: Tensor) -> Tensor:
        frames = self.encode_frames(obs[keys.DEPTH], target, seen)
        return self.condition(
            frames,
            obs[keys.GOAL],
            goal_mask,
            obs.get(keys.MEMORY_DEPTH),
            obs.get(keys.MEMORY_TARGET),
            obs.get(keys.MEMORY_AGE),
            obs.get(keys.MEMORY_VALID),
            obs.get(keys.SCAN_RASTER),
            obs.get(keys.SEARCH),
            obs.get(keys.SEARCH_VALID),
        )
