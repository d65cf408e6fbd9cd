"""Main-policy architecture: the fixed network whose parameters the hypernetwork generates.

The layout of the flat parameter vector ``theta`` is defined here once and shared by the torch training
code (:mod:`offline.common.hypernet`) and the numpy serving runtime
(:mod:`policy_artefact.numpy_runtime`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

ACTIVATIONS = ("tanh", "relu")


@dataclass(frozen=True)
class MainPolicySpec:
    """Gaussian MLP actor ``obs_n -> (mean, log_std)``; mean is in normalised action space [-1, 1].

    Layers: ``l0 .. l{k-1}`` hidden (activation), ``mu`` linear output, ``log_std`` state-independent.
    """

    obs_dim: int
    act_dim: int
    hidden: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    _layout: tuple[tuple[str, tuple[int, ...]], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        hidden = tuple(int(h) for h in self.hidden)
        object.__setattr__(self, "hidden", hidden)
        if int(self.obs_dim) < 1 or int(self.act_dim) < 1:
            raise ValueError(f"obs_dim and act_dim must be >= 1, got {self.obs_dim}, {self.act_dim}")
        if not hidden or any(h < 1 for h in hidden):
            raise ValueError(f"hidden must be a non-empty tuple of positive sizes, got {self.hidden}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {self.activation!r}")
        layout: list[tuple[str, tuple[int, ...]]] = []
        fan_in = int(self.obs_dim)
        for i, h in enumerate(hidden):
            layout += [(f"l{i}.weight", (h, fan_in)), (f"l{i}.bias", (h,))]
            fan_in = h
        layout += [
            ("mu.weight", (int(self.act_dim), fan_in)),
            ("mu.bias", (int(self.act_dim),)),
            ("log_std", (int(self.act_dim),)),
        ]
        object.__setattr__(self, "_layout", tuple(layout))

    def param_layout(self) -> list[tuple[str, tuple[int, ...]]]:
        """Ordered ``(name, shape)`` of every parameter as it appears in the flat ``theta`` vector."""
        return list(self._layout)

    def param_slices(self) -> list[tuple[str, int, int, tuple[int, ...]]]:
        """Ordered ``(name, start, stop, shape)`` offsets into ``theta``."""
        out, o = [], 0
        for name, shape in self._layout:
            n = 1
            for s in shape:
                n *= s
            out.append((name, o, o + n, shape))
            o += n
        return out

    @property
    def n_params(self) -> int:
        return self.param_slices()[-1][2]

    @property
    def n_hidden_layers(self) -> int:
        return len(self.hidden)

    def to_manifest(self) -> dict[str, Any]:
        """The ``main_policy`` section of an artefact manifest."""
        return {"hidden": list(self.hidden), "activation": self.activation}

    @classmethod
    def from_manifest(cls, obs_dim: int, act_dim: int, section: dict[str, Any]) -> MainPolicySpec:
        return cls(
            obs_dim=int(obs_dim),
            act_dim=int(act_dim),
            hidden=tuple(int(h) for h in section["hidden"]),
            activation=str(section.get("activation", "tanh")),
        )
