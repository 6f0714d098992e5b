#!/usr/bin/env bash
# Trains a mixed-regime (or at-limit) policy in one command (after scripts/build.sh): the training
# sets (Map A, density 0.2; no evaluation set uses their seeds), `atrs train`, the export and the
# learning curves. It writes nothing tracked: the shipped files in data/models/ and their curves in
# docs/ were made by this recipe on earlier code (data/models/README.md says which and how this
# code's run compares).
# Usage: scripts/train_policy.sh [OUT_DIR] [POLICY]   (default runs/policy[_limit], OUT_DIR/policy.pt)
# Environment: REGIME (default: mixed), CONFIG (training settings instead of the regime's), SEED
# (atrs train --seed; default the config's)
#   mixed    initial durations from the generator's default to the speed limit, speed factors
#            0.6 / 0.7 / 0.8 / 0.9, each 25 short + 12 medium + 6 long chains, and 1.0 with
#            100 + 48 + 24 (half the chains at the limit, where splits pay), seeds 131-145;
#            configs/train_policy.json (the extended observation, the tight solver preset, ADMM
#            alone, seed 3); validation chains (atrs train --validation) at speed factors 0.9
#            (10 + 5 + 2) and 1.0 (20 + 10 + 4), seeds 351-356, and the export of the best
#            checkpoint (OUT_DIR/best.pt) with the deployment gate 0.85
#   limit    seeds 111-113 at speed factor 1.0 only, 200 + 100 + 50 chains,
#            configs/train_policy_limit.json (the paper's observation, the tight preset); the last
#            checkpoint
# Curves: OUT_DIR/training.png. Same seed and thread count reproduce the same weights; Ctrl-C
# checkpoints, and running the script again resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
regime=${REGIME:-mixed}
case "$regime" in
  mixed)
    specs=()
    seed=131
    for f in 0.6 0.7 0.8 0.9 1.0; do
      counts=(short:25 medium:12 long:6)
      if [ "$f" = 1.0 ]; then counts=(short:100 medium:48 long:24); fi  # half the chains at the limit
      for lc in "${counts[@]}"; do specs+=("$f:$lc:$seed"); seed=$((seed + 1)); done
    done
    validation_specs=(0.9:short:10:351 0.9:medium:5:352 0.9:long:2:353 1.0:short:20:354 1.0:medium:10:355 1.0:long:4:356)
    config=configs/train_policy.json suffix=
    # The deployment gate recorded in the file: no split below time tightness 0.85 (chains looser
    # than speed factor ~0.85; docs/BENCHMARKS.md, "One policy in every regime").
    export_args=(--min-time-tightness 0.85)
    title="atrs train (configs/train_policy.json): speed factors 0.6-1.0, 10 000 episodes" ;;
  limit)
    specs=(1.0:short:200:111 1.0:medium:100:112 1.0:long:50:113)
    validation_specs=()
    config=configs/train_policy_limit.json suffix=_limit
    export_args=()
    title="atrs train (configs/train_policy_limit.json): durations at the speed limit, 10 000 episodes" ;;
  *) echo "train_policy.sh: REGIME must be mixed or limit, not '$regime'" >&2; exit 2 ;;
esac
config=${CONFIG:-$config}
out=${1:-runs/policy$suffix}
policy=${2:-$out/policy.pt}
plot=$out/training.png
atrs=build/apps/atrs
mkdir -p "$out"
# make_set KIND SPEC: OUT_DIR/KIND_<length>_sf<factor>.json from SPEC = factor:length:count:seed.
make_set() {
  local sf length count seed
  IFS=: read -r sf length count seed <<<"$2"
  set_path="$out/${1}_${length}_sf${sf}.json"
  [ -f "$set_path" ] || "$atrs" generate --map perlin --density 0.2 --length "$length" --count "$count" \
    --seed "$seed" --speed-factor "$sf" --out "$set_path" 2>/dev/null
}
sets=() validate=() checkpoint="$out/checkpoint.pt"
for spec in "${specs[@]}"; do make_set train "$spec"; sets+=("$set_path"); done
for spec in ${validation_specs[@]+"${validation_specs[@]}"}; do
  make_set val "$spec"
  validate+=("$set_path")
done
if [ ${#validate[@]} -gt 0 ]; then validate=(--validation "${validate[@]}") checkpoint="$out/best.pt"; fi
resume=()
if [ -f "$out/checkpoint.pt" ]; then resume=(--resume); fi
seed_arg=()
if [ -n "${SEED:-}" ]; then seed_arg=(--seed "$SEED"); fi
"$atrs" train --config "$config" --problems "${sets[@]}" ${validate[@]+"${validate[@]}"} --out "$out" --threads 2 \
  ${seed_arg[@]+"${seed_arg[@]}"} ${resume[@]+"${resume[@]}"}
"$atrs" export --checkpoint "$checkpoint" --out "$policy" "${export_args[@]}"
plot_validation=()
if [ ${#validate[@]} -gt 0 ]; then plot_validation=(--validation "$out/validation.csv"); fi
/usr/bin/python3 scripts/plot_training.py "$out/log.csv" --out "$plot" --smooth 10 --title "$title" \
  ${plot_validation[@]+"${plot_validation[@]}"}
