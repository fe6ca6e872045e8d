"""Train a shared-policy RL baseline (MaskablePPO or SAC) on a batch of roundabout worlds.

Example (the shipped policy, see the README)::

    nice -n 10 python scripts/train_rl.py --algo ppo --mix case1=8,case2=8 --seed 0 \
        --total-steps 4000000 --out runs/ppo_seed0 --ship baselines/models/ppo_roundabout.zip

``--mix`` gives the number of worlds per scenario (``case1``, ``case2``, ``demand``,
``penetration``; ``--set n_cav=3`` etc. passes config overrides to every world). Writes
under ``--out``: ``model.zip`` and ``model.json`` (the config, wall time, throughput),
TensorBoard logs (``tb/``), ``evaluations.jsonl`` (held-out evaluations every
``--eval-every`` steps: collision rate, PET violation rate, average speed, CAV exit share on
case1 and case2), ``checkpoints/`` and the training curve ``training.png``. ``--resume
CKPT`` continues from a checkpoint up to ``--total-steps`` in all; ``--init MODEL`` starts a
new run from a saved model's network (fine-tuning; e.g. PPO from the MCTS-distilled policy)
and ``--hyper KEY=VALUE`` overrides a hyperparameter of
:func:`baselines.rl_train.make_model`. ``--ship PATH`` copies the final model (and its
``.json``) there. The last line on stdout is a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from baselines.rl import ALGOS
from baselines.rl_plot import plot_training
from baselines.rl_train import DEFAULT_PENALTY, TrainConfig, train


def _mix(text: str) -> dict[str, int]:
    out: dict[str, int] = {}
    for part in text.split(","):
        name, _, count = part.partition("=")
        if not count.isdigit():
            raise argparse.ArgumentTypeError(f"bad --mix entry {part!r}; expected NAME=COUNT")
        out[name.strip()] = int(count)
    return out


def _value(text: str) -> object:
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def key_values(parser: argparse.ArgumentParser, items: list[str], flag: str) -> dict[str, object]:
    """``KEY=VALUE`` items as a dict (values as int, float or str); a bad item is an error."""
    out: dict[str, object] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            parser.error(f"bad {flag} {item!r}; expected KEY=VALUE")
        out[key] = _value(value)
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="ppo", choices=ALGOS)
    parser.add_argument("--mix", type=_mix, default={"case1": 8, "case2": 8},
                        help="worlds per scenario, e.g. case1=8,case2=8")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--total-steps", type=int, default=4_000_000)
    parser.add_argument("--reward-model", default="interim", choices=["interim", "paper"])
    parser.add_argument("--penalty", type=float, default=DEFAULT_PENALTY,
                        help="collision / off-road penalty of the interim reward")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="config override for every world (repeatable)")
    parser.add_argument("--eval-every", type=int, default=500_000)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--checkpoint-every", type=int, default=1_000_000)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--resume", type=Path, help="checkpoint .zip to continue from")
    parser.add_argument("--init", type=Path,
                        help="saved model whose network starts the training (fine-tuning)")
    parser.add_argument("--hyper", action="append", default=[], metavar="KEY=VALUE",
                        help="algorithm hyperparameter over the defaults (repeatable)")
    parser.add_argument("--ship", type=Path, help="copy the final model here")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    overrides = key_values(parser, args.set, "--set")
    hyper = key_values(parser, args.hyper, "--hyper")
    try:
        config = TrainConfig(algo=args.algo, mix=args.mix, seed=args.seed,
                             total_steps=args.total_steps, reward_model=args.reward_model,
                             penalty=args.penalty, overrides=overrides,
                             eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                             checkpoint_every=args.checkpoint_every, hyper=hyper,
                             init=None if args.init is None else str(args.init))
    except ValueError as err:
        parser.error(str(err))
    train(config, args.out, resume=args.resume, progress=not args.no_progress)
    meta = json.loads((args.out / "model.json").read_text())
    evaluations = args.out / "evaluations.jsonl"
    if evaluations.exists():
        plot_training(evaluations, args.out / "training.png", title=f"{args.algo} seed "
                      f"{args.seed}")
    if args.ship is not None:
        args.ship.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(args.out / "model.zip", args.ship)
        shutil.copyfile(args.out / "model.json", args.ship.with_suffix(".json"))
    summary = {k: meta[k] for k in ("algo", "seed", "timesteps", "wall_s", "slot_steps_per_s",
                                    "agent_steps_per_s")}
    if evaluations.exists():
        last = json.loads(evaluations.read_text().splitlines()[-1])
        summary["last_eval"] = last
    sys.stdout.write(json.dumps(summary) + "\n")


if __name__ == "__main__":
    main()
