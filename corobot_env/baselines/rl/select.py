"""Pick the model of a run to ship: the best validation success, ties to the latest.

SB3's ``EvalCallback`` keeps ``best/`` by mean validation *return*; with a handful of validation
episodes several evaluations often tie on success and the return then decides by noise (in the
shipped run it picked the 40k-step model, trained on only the easier half of the curriculum).
This rule uses the success rate (what is reported) and, among ties, the most trained model. It
reads only the run's validation evaluations, never the test split.

>>> import numpy as np
>>> _choose(np.array([40, 80, 120]), np.array([0.5, 0.67, 0.67]))
120
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.rl.errors import RLError


def _choose(timesteps: npt.NDArray[np.int64], success: npt.NDArray[np.float64]) -> int:
    """The step count with the highest success rate; the latest among equal ones."""
    best = float(np.max(success))
    return int(np.max(timesteps[np.isclose(success, best)]))


def select_model(run: str | Path, algo: str = "ppo") -> Path:
    """The ``.zip`` of ``run`` to ship (see the module docstring).

    Candidates are the periodic checkpoints ``checkpoints/<algo>_<steps>_steps.zip`` saved at
    the evaluation steps of ``eval/evaluations.npz``; without evaluations (or checkpoints at
    their steps) it is the final ``<algo>.zip``.

    Raises:
        RLError: the run has no final model either.
    """
    run = Path(run)
    final = run / f"{algo}.zip"
    ev = run / "eval" / "evaluations.npz"
    if ev.is_file():
        data = np.load(ev)
        steps = np.asarray(data["timesteps"], dtype=np.int64)
        if "successes" in data and data["successes"].size:
            rate = np.asarray(data["successes"], dtype=np.float64).mean(axis=1)
            have = np.array(
                [(run / "checkpoints" / f"{algo}_{t}_steps.zip").is_file() for t in steps]
            )
            if have.any():
                t = _choose(steps[have], rate[have])
                return run / "checkpoints" / f"{algo}_{t}_steps.zip"
    if not final.is_file():
        raise RLError(f"select_model: {run} holds neither evaluated checkpoints nor {final.name}")
    return final


def main(argv: list[str] | None = None) -> int:
    """``python -m corobot_env.baselines.rl.select RUN``: print the stem of the chosen model."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    print(str(select_model(args[0]))[: -len(".zip")])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
