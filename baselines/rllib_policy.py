"""An RLlib-trained shared policy behind the common agent API (planner ``rllib``).

``planners.make("rllib", path=RUN_DIR)`` loads the shared policy's RLModule from the
checkpoint a :func:`baselines.rllib_train.train` run wrote (``RUN_DIR`` is the run's output
directory, its ``checkpoint`` directory, or the RLModule directory itself) and acts for
every live CAV with the mode of its action distribution (argmax of the logits), without
action masks, as it was trained (:mod:`baselines.rllib_train`). From the command line:
``python scripts/simulate.py --planner rllib --model RUN_DIR``.

Needs ``ray[rllib]`` (the ``rllib`` extra) and torch.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from ray.rllib.core import Columns
from ray.rllib.core.rl_module.rl_module import RLModule

from baselines.rllib_train import CHECKPOINT, POLICY, module_path
from roundabout_env.env import Snapshot


def _module_dir(path: Path) -> Path:
    """The RLModule directory of a run directory, its checkpoint, or the module itself."""
    for candidate in (module_path(path), module_path(path.parent), path):
        if any(candidate.glob("module_state*")):
            return candidate
    raise ValueError(f"no RLlib policy {POLICY!r} under {path}: expected a run directory of "
                     f"scripts/train_rllib.py (with {CHECKPOINT}/), its {CHECKPOINT} directory "
                     "or an RLModule checkpoint directory")


class RllibPolicy:
    """A trained RLlib ``RLModule`` acting deterministically for every live CAV.

    Args:
        path: a run directory of ``scripts/train_rllib.py``, its checkpoint, or the
            RLModule checkpoint directory.
        name: the planner's name.

    Raises:
        ValueError: ``path`` holds no such checkpoint.
    """

    def __init__(self, path: str | Path, *, name: str = "rllib") -> None:
        path = Path(path)
        if not path.exists():
            raise ValueError(f"RLlib checkpoint {path} does not exist; train one with "
                             "scripts/train_rllib.py")
        torch.set_num_threads(1)
        self.module = RLModule.from_checkpoint(str(_module_dir(path).resolve()))
        self.module.eval()
        self.name = name
        self.last_stats: dict[str, float] = {}

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: a deterministic policy has no state between steps."""
        self.last_stats = {}

    def act(self, observations: dict[str, np.ndarray], snapshot: Snapshot) -> dict[str, Any]:
        """One discrete action per live agent of ``snapshot``.

        Raises:
            ValueError: the episode runs continuous actions (the policy is discrete).
        """
        start = time.perf_counter()
        if snapshot.action_type != "discrete":
            raise ValueError(f"the RLlib policy acts with discrete actions; the episode runs "
                             f"action_type={snapshot.action_type!r}")
        agents = list(snapshot.agents)
        out: dict[str, Any] = {}
        if agents:
            obs = torch.from_numpy(np.stack([observations[a] for a in agents]))
            with torch.no_grad():
                logits = self.module.forward_inference({Columns.OBS: obs})[
                    Columns.ACTION_DIST_INPUTS]
            out = {a: int(k) for a, k in zip(agents, logits.argmax(dim=1).tolist(),
                                              strict=True)}
        self.last_stats = {"wall_time_s": time.perf_counter() - start}
        return out


def rllib(path: str | Path | None = None, **kw: Any) -> RllibPolicy:
    """The RLlib PPO policy saved under ``path`` (required: none is shipped)."""
    if path is None:
        raise ValueError("rllib needs path=... (from the command line --model RUN_DIR): no "
                         "RLlib policy is shipped; train one with scripts/train_rllib.py")
    return RllibPolicy(path, **kw)
