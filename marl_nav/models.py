"""Learned robot networks on disk: file names, the model file format, building and loading a Q-network.

A run directory holds `model.pt` (the final weights), `best_model.pt` (the snapshot chosen on
held-out training episodes) and `checkpoint.pt` (the full training state, which embeds the model).
Every file holds only tensors, numbers, strings, lists and dicts, so `torch.load(weights_only=True)`
reads it without running pickled code. A missing, truncated or mismatched file raises a one-line
`CheckpointError` naming the file and the problem. The planners, the evaluation and the training
loop all read and write models through this module.
"""

from __future__ import annotations

import io
from pathlib import Path

import torch
from torch import nn
from torchrl.modules import MLP

from marl_nav.files import atomic_write_bytes

MODEL, BEST_MODEL, CHECKPOINT = "model.pt", "best_model.pt", "checkpoint.pt"
CHECKPOINT_FORMAT, MODEL_FORMAT, VERSION = "marl-nav/dqn-checkpoint", "marl-nav/dqn-model", 1


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable or does not fit; the message names the file."""


def atomic_torch_save(obj, path: str | Path) -> Path:
    """`torch.save` atomically. Serialized in memory first: saved to a file, torch names the
    archive's records after that (temporary) file, and equal weights would differ in bytes."""
    buf = io.BytesIO()
    torch.save(obj, buf)
    return atomic_write_bytes(path, buf.getvalue())


def torch_load(path: Path, what: str) -> dict:
    """A dict saved with torch.save, loaded with weights_only; one-line errors naming `path`."""
    if not path.is_file():
        raise CheckpointError(f"{path}: {what} not found")
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # truncated zip, bad magic, unsafe pickle content...
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        # torch's weights-only refusal goes on to suggest weights_only=False: not advice we give
        reason = reason.split(". In PyTorch")[0]
        raise CheckpointError(f"{path}: unreadable {what} (truncated or corrupted?): {reason}") from None
    if not isinstance(obj, dict):
        raise CheckpointError(f"{path}: not a marl-nav {what} (got {type(obj).__name__})")
    return obj


def check_format(obj: dict, path: Path, fmt: str, keys: tuple[str, ...]) -> None:
    """Refuse a file of another format or version, or one missing `keys`."""
    if obj.get("format") != fmt:
        raise CheckpointError(f"{path}: not a {fmt} file (format {obj.get('format')!r})")
    if obj.get("version") != VERSION:
        raise CheckpointError(f"{path}: version {obj.get('version')!r} is not supported; allowed: {VERSION}")
    missing = [k for k in keys if k not in obj]
    if missing:
        raise CheckpointError(f"{path}: missing entries {', '.join(missing)}")


def q_network(obs_dim: int, n_actions: int, hidden: tuple[int, ...]) -> MLP:
    """The Q-network: an MLP obs_dim - hidden... - n_actions with ReLU (paper 8-128-64-4), linear output."""
    return MLP(in_features=obs_dim, out_features=n_actions, num_cells=list(hidden), activation_class=nn.ReLU)


def model_payload(q_net: nn.Module) -> dict:
    """What `model.pt` holds: the layer sizes and a copy of the weights."""
    layers = [m for m in q_net.modules() if isinstance(m, nn.Linear)]
    return {
        "format": MODEL_FORMAT,
        "version": VERSION,
        "obs_dim": layers[0].in_features,
        "n_actions": layers[-1].out_features,
        "hidden": [m.out_features for m in layers[:-1]],
        "state_dict": {k: v.detach().clone() for k, v in q_net.state_dict().items()},
    }


def model_file(path: str | Path) -> Path:
    """The weights file a path names: a file as is; a run directory's `best_model.pt`, else its `model.pt`."""
    path = Path(path)
    if path.is_dir():
        return path / BEST_MODEL if (path / BEST_MODEL).is_file() else path / MODEL
    return path


def load_model(path: str | Path) -> nn.Module:
    """The Q-network (an MLP in eval mode) saved in a `model.pt` / `best_model.pt` (or a full `checkpoint.pt`)."""
    path = Path(path)
    obj = torch_load(path, "model file")
    if obj.get("format") == CHECKPOINT_FORMAT:
        obj = obj.get("model", {})
    check_format(obj, path, MODEL_FORMAT, ("obs_dim", "n_actions", "hidden", "state_dict"))
    net = q_network(obj["obs_dim"], obj["n_actions"], tuple(obj["hidden"]))
    try:
        net.load_state_dict(obj["state_dict"])
    except RuntimeError as err:
        raise CheckpointError(
            f"{path}: weights do not fit an MLP {obj['hidden']}: {str(err).splitlines()[0]}"
        ) from None
    return net.eval()
