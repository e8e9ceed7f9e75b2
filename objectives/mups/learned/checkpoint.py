"""Saving and loading the learned policy's checkpoint (a state dict plus provenance), always with
``torch.load(..., weights_only=True)``; a missing or malformed file is one clear ConfigError."""
from __future__ import annotations

import hashlib
from pathlib import Path

import torch

from objectives.mups.formulas.frame import FRAME_SIZE, PRIVILEGED_SIZE
from objectives.mups.learned.networks import PrivilegedActor
from objectives.space import ConfigError

SHIPPED = Path(__file__).with_name("policy.pt")  # the checkpoint shipped with the repository
FORWARD = Path(__file__).with_name("policy_forward.pt")  # mups_forward's (recipe=forward, docs/policies.md)
FORMAT = "surge-bench/learned-policy/1"


def save(path: Path, actor: torch.nn.Module, meta: dict, extra: dict | None = None) -> None:
    """Write {format, actor state dict, meta (config, commit, ...), extra (optimizer states, ...)}."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {"format": FORMAT, "actor": {k: v.detach().cpu() for k, v in actor.state_dict().items()},
            "meta": meta, **(extra or {})}
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)


def resolve(path) -> Path:
    """The checkpoint file of a config's ``checkpoint``: the path as given (absolute, or relative to the
    working directory) where that file exists, else a shipped checkpoint of that name next to this
    module (``policy_forward.pt``), so configs name shipped files without an absolute path."""
    path = Path(path)
    if not path.is_absolute() and not path.exists() and (SHIPPED.parent / path).is_file():
        return SHIPPED.parent / path
    return path


def load_blob(path: Path) -> dict:
    """Load a policy checkpoint's dict; ConfigError naming objective.policy.checkpoint when it is not one."""
    path = resolve(path)
    if not path.is_file():
        raise ConfigError(f"objective.policy.checkpoint: no such file {str(path)!r} "
                          f"(train one with `python -m mups_tools.train_policy`, or leave it unset for the shipped one)")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # pickle / zip errors of a wrong file
        raise ConfigError(f"objective.policy.checkpoint: {str(path)!r} is not a policy checkpoint "
                          f"({type(exc).__name__}: {exc})") from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT or "actor" not in blob:
        raise ConfigError(f"objective.policy.checkpoint: {str(path)!r} is not a {FORMAT} checkpoint")
    return blob


def load_actor(path: Path) -> tuple[PrivilegedActor, dict]:
    """The actor network (float32, as trained) and its meta, with the file's sha256 added."""
    blob = load_blob(path)
    w = blob["actor"].get("encoder.0.weight") if isinstance(blob["actor"], dict) else None
    privileged = int(w.shape[1]) if w is not None and w.ndim == 2 and w.shape[1] >= PRIVILEGED_SIZE else PRIVILEGED_SIZE
    actor = PrivilegedActor(FRAME_SIZE + privileged, 2)  # 13 privileged inputs, + 4 for mups_leg
    try:
        actor.load_state_dict(blob["actor"])
    except RuntimeError as exc:
        raise ConfigError(f"objective.policy.checkpoint: {str(path)!r} does not fit the actor of facts §9.3 "
                          f"({exc})") from None
    meta = dict(blob.get("meta", {}))
    meta["sha256"] = hashlib.sha256(resolve(path).read_bytes()).hexdigest()[:16]
    return actor, meta
