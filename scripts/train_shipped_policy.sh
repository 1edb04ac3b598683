#!/usr/bin/env bash
# Train, ship and evaluate the small PPO policy of corobot_env/data/policies/ (about 30 min on
# 2 CPU cores). Writes ppo-campus-easy.{zip,vecnormalize.npz,json} (model, VecNormalize
# statistics, sidecar with config + observation-layout fingerprint), .curve.png (training curve)
# and .eval.json (`corobot eval` on the campus-easy test split, 2 seeds per scenario).
# The shipped model is the run's periodic checkpoint with the highest success rate on the
# validation pool (held-out *train* pairs), the latest among ties
# (corobot_env.baselines.rl.select), else the final model; the test split is only evaluated.
#
#   nice -n 5 bash scripts/train_shipped_policy.sh             # RUN=folder for the run's files
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
RUN=${RUN:-${TMPDIR:-/tmp}/corobot-shipped-ppo}
DEST=corobot_env/data/policies
NAME=ppo-campus-easy
rm -rf "$RUN"
"$PY" -m corobot_env.cli train --config "$DEST/$NAME.train.toml" --out "$RUN" --quiet
SRC=$("$PY" -m corobot_env.baselines.rl.select "$RUN")
echo "shipping $SRC"
for ext in zip vecnormalize.npz json; do cp "$SRC.$ext" "$DEST/$NAME.$ext"; done
cp "$RUN/curve.png" "$DEST/$NAME.curve.png"
"$PY" -m corobot_env.cli eval --policy ppo --suite campus-easy --episodes 20 --out "$RUN/eval"
cp "$RUN/eval/eval.json" "$DEST/$NAME.eval.json"
ls -l "$DEST"
