#!/usr/bin/env bash
# Train, ship and evaluate ppo-corpus: PPO on the train splits of all ten shipped worlds (easy
# then hard pairs, one RobotBatch of 20 robots, per-episode sensor randomisation), config
# corobot_env/data/policies/ppo-corpus.train.toml. By design ≤ 2 h on the 2-core reference
# machine: world build/cache load (≤ 3 min), 75 min of learning (max_wall_s), selection, then
# `corobot eval` on campus-hard (20 episodes) and corpus-hard (one per test pair).
#
# The shipped model is the periodic checkpoint with the highest validation success (held-out
# *train* pairs of every world), the latest among ties (corobot_env.baselines.rl.select); the
# test splits are only evaluated. It is shipped only when its corpus-hard success beats the
# policy shipped now, the one `--policy ppo` picks (an earlier ppo-corpus, which it would
# replace, included; SHIP_ANYWAY=1 skips that check); the sidecar gets a `shipped_at` stamp,
# which makes it the one `corobot eval --policy ppo` picks.
#
# The policy observes the global plan (the prior map's cost-to-go field in the robot frame,
# [plan] in the config; docs/rl.md) besides the scan, goal and velocity.
#
#   nice -n 5 bash scripts/train_corpus_policy.sh        # RUN=folder for the run's files
#   MAX_WALL_S=2700 bash scripts/train_corpus_policy.sh  # a shorter learning budget, s
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
RUN=${RUN:-${TMPDIR:-/tmp}/corobot-corpus-ppo}
DEST=corobot_env/data/policies
NAME=ppo-corpus
if [ "${SKIP_TRAIN:-0}" != 1 ]; then  # SKIP_TRAIN=1: ship from a finished run in $RUN
  rm -rf "$RUN"
  WALL=()
  if [ -n "${MAX_WALL_S:-}" ]; then WALL=(--max-wall-s "$MAX_WALL_S"); fi
  "$PY" -m corobot_env.cli train --config "$DEST/$NAME.train.toml" --out "$RUN" --quiet "${WALL[@]}"
fi
SRC=$("$PY" -m corobot_env.baselines.rl.select "$RUN")
echo "selected $SRC"
"$PY" -m corobot_env.baselines.rl.curve "$RUN" "$RUN/curve.png"
"$PY" -m corobot_env.cli eval --policy "ppo:$SRC.zip" --suite corpus-hard --out "$RUN/eval-corpus-hard"
"$PY" -m corobot_env.cli eval --policy "ppo:$SRC.zip" --suite campus-hard --episodes 20 \
  --out "$RUN/eval-campus-hard"
# the policy `--policy ppo` picks now (the newest shipped; an earlier ppo-corpus included)
OLD=$("$PY" -c "from corobot_env.baselines.rl.checkpoints import shipped_policies as s; \
print(next((str(p)[:-4] for p in s('ppo')), ''))")
if [ -n "$OLD" ] && [ "${SHIP_ANYWAY:-0}" != 1 ]; then
  "$PY" -m corobot_env.cli eval --policy "ppo:$OLD.zip" --suite corpus-hard --out "$RUN/eval-old"
  if ! "$PY" -c "import json,sys; r=lambda d: json.load(open(d+'/eval.json'))['successes']; \
sys.exit(r('$RUN/eval-corpus-hard') <= r('$RUN/eval-old'))"; then
    echo "not shipped: $SRC is no better than $OLD on corpus-hard"; exit 1
  fi
fi
for ext in zip vecnormalize.npz; do cp "$SRC.$ext" "$DEST/$NAME.$ext"; done
"$PY" -m corobot_env.baselines.rl.compact "$DEST/$NAME.zip"  # weights only: no Adam moments
"$PY" -c "import json,sys,datetime as d; m=json.load(open('$SRC.json')); \
m['shipped_at']=d.datetime.now(d.timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ'); \
open('$DEST/$NAME.json','w').write(json.dumps(m, indent=1)+'\n')"
cp "$RUN/curve.png" "$DEST/$NAME.curve.png"
cp "$RUN/eval-corpus-hard/eval.json" "$DEST/$NAME.eval.json"
ls -l "$DEST"
