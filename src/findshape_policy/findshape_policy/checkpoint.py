"""Checkpoints: a folder with ``model.safetensors`` (weights) and ``config.json`` (what they
are: variant, sizes, encoder, gate, training config and progress).

Loading never executes code from the files: weights come through safetensors, the rest is
JSON. Every mismatch (missing file, truncated weights, another variant, other sizes) raises
one ``CheckpointError`` that names it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from .model import VARIANTS, FleetPolicy, ModelConfig

FORMAT = "findshape-policy"
FORMAT_VERSION = 1
WEIGHTS = "model.safetensors"
CONFIG = "config.json"
DEFAULT_DIR = Path(__file__).parent / "data" / "default"


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; the message says which and why."""


@dataclass
class Checkpoint:
    path: Path
    model_config: ModelConfig
    state_dict: dict[str, torch.Tensor]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def encoder(self) -> str:
        return self.meta.get("encoder", "default")

    @property
    def gating_config(self) -> dict | None:
        return self.meta.get("gating")

    @property
    def encoder_features(self) -> str:
        """What the encoder must produce for this checkpoint's gate (see TextEncoder)."""
        return features_for(self.gating_config)

    def gating_state_dict(self) -> dict[str, torch.Tensor]:
        """The gating module's weights alone (what the language node serves)."""
        return {
            k[len("gating.") :]: v for k, v in self.state_dict.items() if k.startswith("gating.")
        }

    def policy_state_dict(self) -> dict[str, torch.Tensor]:
        return {
            k[len("policy.") :]: v for k, v in self.state_dict.items() if k.startswith("policy.")
        }


def features_for(gating_config: dict | None) -> str:
    """Token features the gate of this config reads (configs without a kind: attention)."""
    from findshape_language.gating import token_features

    return token_features((gating_config or {}).get("kind", "attention"))


def resolve(path: str | Path) -> Path:
    """``"default"`` -> the shipped checkpoint; a file inside a checkpoint -> its folder."""
    if str(path) == "default":
        return DEFAULT_DIR
    p = Path(path)
    return p.parent if p.suffix in (".safetensors", ".json") else p


def save_checkpoint(path: str | Path, state_dict: dict[str, torch.Tensor], meta: dict) -> Path:
    """Write weights and config atomically (temp files, then rename)."""
    from safetensors.torch import save_file

    folder = resolve(path)
    folder.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().cpu().contiguous() for k, v in state_dict.items()}
    meta = {"format": FORMAT, "version": FORMAT_VERSION, **meta}
    tmp_w, tmp_c = folder / (WEIGHTS + ".tmp"), folder / (CONFIG + ".tmp")
    save_file(tensors, str(tmp_w))
    tmp_c.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    tmp_w.replace(folder / WEIGHTS)
    tmp_c.replace(folder / CONFIG)
    return folder


def load_checkpoint(path: str | Path, expect_variant: str | None = None) -> Checkpoint:
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    folder = resolve(path)
    weights, config = folder / WEIGHTS, folder / CONFIG
    if not weights.is_file() or not config.is_file():
        missing = [str(p) for p in (weights, config) if not p.is_file()]
        raise CheckpointError(
            f"no checkpoint at {folder}: missing {', '.join(missing)} "
            f"(a checkpoint is a folder with {WEIGHTS} and {CONFIG}; or pass 'default')"
        )
    try:
        meta = json.loads(config.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"checkpoint config {config} is not valid JSON: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CheckpointError(f"{config} is not a FindShape policy config (format={FORMAT!r})")
    if meta.get("version") != FORMAT_VERSION:
        raise CheckpointError(
            f"{config} has format version {meta.get('version')!r}; this code reads {FORMAT_VERSION}"
        )
    try:
        # Checkpoints written before gate_stage existed gate the conv features.
        model_config = ModelConfig(**{"gate_stage": "features", **meta["model"]})
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(
            f"{config}: bad model section ({exc}); variants: {VARIANTS}"
        ) from None
    if expect_variant is not None and model_config.variant != expect_variant:
        raise CheckpointError(
            f"checkpoint {folder} is variant {model_config.variant!r}, expected {expect_variant!r}"
        )
    try:
        state = load_file(str(weights))
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(
            f"checkpoint weights {weights} are unreadable (truncated or not safetensors): {exc}"
        ) from None
    ckpt = Checkpoint(folder, model_config, state, meta)
    check_shapes(ckpt)
    return ckpt


def check_shapes(ckpt: Checkpoint) -> None:
    """Compare the stored policy tensors with what the config builds; name any mismatch."""
    expected = FleetPolicy(ckpt.model_config).state_dict()
    stored = ckpt.policy_state_dict()
    for name, tensor in expected.items():
        if name not in stored:
            raise CheckpointError(
                f"checkpoint {ckpt.path}: tensor 'policy.{name}' is missing for variant "
                f"{ckpt.model_config.variant!r} with sizes {ckpt.model_config.to_dict()}"
            )
        if tuple(stored[name].shape) != tuple(tensor.shape):
            raise CheckpointError(
                f"checkpoint {ckpt.path}: tensor 'policy.{name}' has shape "
                f"{tuple(stored[name].shape)} but its config (variant "
                f"{ckpt.model_config.variant!r}) expects {tuple(tensor.shape)}"
            )
    extra = sorted(set(stored) - set(expected))
    if extra:
        raise CheckpointError(
            f"checkpoint {ckpt.path}: unexpected tensors for variant "
            f"{ckpt.model_config.variant!r}: {', '.join('policy.' + e for e in extra[:5])}"
        )
