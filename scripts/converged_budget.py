"""Print the env steps per policy at which a pilot run's pi_base has converged.

    python scripts/converged_budget.py RUN_DIR [--share 0.9] [--step 10000]

RUN_DIR is an experiment that trained ``base`` (and ``base-f1``) on several seeds at a long
budget; the answer is where their mean learning curve makes ``share`` of its gain
(:func:`ctxtree.experiments.curves.converged_budget`), rounded up to ``step``.
"""

from __future__ import annotations

import argparse

from ctxtree.experiments.curves import converged_budget


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir")
    parser.add_argument("--share", type=float, default=0.9)
    parser.add_argument("--step", type=int, default=10_000)
    args = parser.parse_args()
    print(converged_budget(args.run_dir, share=args.share, step=args.step))


if __name__ == "__main__":
    main()
