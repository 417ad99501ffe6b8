"""Print the env steps per policy at which a pilot run's pi_base has converged.

    python scripts/converged_budget.py RUN_DIR [--share 0.9] [--step 10000]

RUN_DIR is an experiment that trained ``base`` (and ``base-f1``) on several seeds at a long
budget; the answer is where their mean learning curve makes ``share`` of its gain
(:func:`ctxtree.experiments.curves.converged_budget`), rounded up to ``step``.
"""

from __future__ import annotations

import argparse
import sys

from ctxtree.experiments.analysis import load_experiment
from ctxtree.experiments.curves import converged_budget, method_curves


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir")
    parser.add_argument("--share", type=float, default=0.9)
    parser.add_argument("--step", type=int, default=10_000)
    args = parser.parse_args()
    budget = converged_budget(args.run_dir, share=args.share, step=args.step)
    curves = method_curves(args.run_dir, ["base", "base-f1"], load_experiment(args.run_dir).cells)
    end = float(curves["env_steps"].max())
    if budget >= 0.9 * end:
        print(
            f"{args.run_dir}: pi_base is still learning at the pilot's end ({end:,.0f} env "
            f"steps); the budget {budget:,} is the pilot's, not a converged one",
            file=sys.stderr,
        )
    print(budget)


if __name__ == "__main__":
    main()
