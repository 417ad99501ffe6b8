"""Progress lines: what the driver and its trials are doing, on stderr."""

from __future__ import annotations

from typing import Any

from ray.tune import Callback

from ctxtree.console import log, shown_return


class TrialProgress(Callback):
    """Prints each node's env steps and return as its trial reports, and failed trials."""

    def on_trial_result(
        self, iteration: int, trials: list, trial: Any, result: dict, **info: Any
    ) -> None:
        if "node_id" not in result:
            return  # Tune's own result of a trial that reported nothing
        ret = result.get("return_mean", float("nan"))
        log(
            f"  node {result.get('node_id')}: {int(result.get('env_steps', 0))} env steps, "
            f"return {shown_return(ret).strip()}"
        )

    def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
        log(f"  node {trial.config.get('node_id')}: trial {trial.trial_id} failed, no retries left")
