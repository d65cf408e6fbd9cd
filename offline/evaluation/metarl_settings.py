"""Settings of the two meta-RL baselines (MAML, PEARL), kept free of torch so that the budgets can carry them.

Time is counted in plant control steps (15 min each, ``plant.core.STEPS_PER_DAY`` = 96 a day).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MAMLSettings:
    """MAML (Finn et al. 2017) over the family's training grid, policy-gradient inner loss.

    Meta-training: each iteration draws ``tasks`` grid specs, collects ``episodes`` rollouts of ``horizon``
    steps per spec with the meta-policy (the adaptation experience), takes ``inner_steps`` gradient steps of
    size ``inner_lr`` on it, collects as many rollouts with each adapted policy and updates the
    meta-parameters through the adaptation (second order unless ``first_order``) with ``outer_epochs`` Adam
    steps of a clipped surrogate. Deployment at a new spec repeats the adaptation: ``episodes`` x
    ``horizon`` steps of experience from that spec, ``inner_steps`` gradient steps."""

    iterations: int = 300
    tasks: int = 8
    episodes: int = 4
    horizon: int = 32  # 8 h
    inner_steps: int = 1
    inner_lr: float = 0.05
    outer_lr: float = 3e-3
    outer_epochs: int = 4
    clip: float = 0.2
    first_order: bool = False
    log_std_init: float = -1.0

    def __post_init__(self) -> None:
        if self.episodes < 2:  # the advantage baseline is the mean over a spec's episodes
            raise ValueError(f"maml.episodes must be >= 2, got {self.episodes}")
        for name in ("iterations", "tasks", "horizon", "inner_steps", "outer_epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"maml.{name} must be >= 1, got {getattr(self, name)}")


@dataclass(frozen=True)
class PEARLSettings:
    """PEARL (Rakelly et al. 2019): product-of-Gaussians context encoder, SAC conditioned on the latent z.

    Meta-training: every iteration each grid spec runs one ``horizon``-step episode (z from the prior, or
    from the posterior of its own replay buffer every other iteration) into its replay buffer, then
    ``grad_steps`` updates on ``meta_batch`` specs, each with ``context`` transitions for the encoder and
    ``batch`` transitions for SAC. Deployment infers z from the zone's last ``context`` transitions (the
    prior before any), re-inferred every step."""

    iterations: int = 200
    warmup_iterations: int = 4  # random actions, prior z
    horizon: int = 32  # 8 h
    grad_steps: int = 50
    meta_batch: int = 8
    batch: int = 128
    context: int = 32  # transitions (8 h)
    latent: int = 5
    hidden: int = 64
    lr: float = 1e-3
    alpha_init: float = 0.1  # entropy temperature at the start (learned towards entropy -act_dim)
    kl_weight: float = 0.1
    reward_scale: float = 0.05
    tau: float = 0.005

    def __post_init__(self) -> None:
        if not 1 <= self.context <= self.horizon:  # a context is a window of one stored episode
            raise ValueError(f"pearl.context must be in 1..horizon ({self.horizon}), got {self.context}")
        for name in ("iterations", "horizon", "grad_steps", "meta_batch", "batch", "latent", "hidden"):
            if getattr(self, name) < 1:
                raise ValueError(f"pearl.{name} must be >= 1, got {getattr(self, name)}")
