#!/usr/bin/env bash
# Distributed runs on this machine (docs/BENCHMARKS.md, "Distributed runs"). After
# scripts/build.sh. For RANKS (default "1 2 4"; 1 = no launcher, the single-process path; more
# ranks than cores are oversubscribed):
#   generate  40 long Map A instances (the file must be the single process's, byte for byte);
#   evaluate  top, heuristic and atrs on the bundled Map A sets (20 short, 20 medium, 10 long);
#             results must equal the single process's but for wall times;
#   train     EPISODES (default 640) episodes of the default settings on the bundled Map A sets;
# then atrs_bench_dist (MPI against c10d/Gloo) on 2 ranks. With OLD=path/to/atrs it also times
# that binary (e.g. the previous main) on the single-process path, alternating with this one,
# REPEATS (default 2) times each. Writes DIR/scaling.csv (default runs/dist) and prints it;
# scripts/plot_dist_scaling.py draws it.
set -euo pipefail
cd "$(dirname "$0")/.."
atrs=${ATRS:-build/apps/atrs}
dir=${DIR:-runs/dist}
ranks_list=${RANKS:-1 2 4}
episodes=${EPISODES:-640}
repeats=${REPEATS:-2}
mkdir -p "$dir"
mpi=(mpirun --oversubscribe)
[ "$(id -u)" -eq 0 ] && mpi+=(--allow-run-as-root)
export OMPI_MCA_btl_vader_single_copy_mechanism=none
py=/usr/bin/python3
sets=(-p data/problems/perlin_0.2_short.json -p data/problems/perlin_0.2_medium.json -p data/problems/perlin_0.2_long.json)

launch() {  # ranks binary args...
  local k=$1; shift
  if [ "$k" = 1 ]; then "$@"; else "${mpi[@]}" -np "$k" "$@"; fi
}
seconds() {  # the wall time of a command, s (its stderr to $LOG, default /dev/null)
  local t0 t1
  t0=$(date +%s%N)
  "$@" > /dev/null 2> "${LOG:-/dev/null}"
  t1=$(date +%s%N)
  awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", (b - a) / 1e9 }'
}
same_results() {  # a.json b.json: equal but for wall times and ranks
  "$py" - "$1" "$2" <<'PY'
import json, sys
def strip(j):
    if isinstance(j, dict):
        return {k: strip(v) for k, v in j.items() if not k.startswith(("time_ms", "inference_ms")) and k != "ranks"}
    return j
a, b = (strip(json.load(open(p))) for p in sys.argv[1:3])
print(1 if a == b else 0)
PY
}

echo "task,ranks,binary,wall_s,identical,detail" > "$dir/scaling.csv"
for k in $ranks_list; do
  rm -rf "$dir/gen_$k.json" "$dir/eval_$k" "$dir/train_$k"
  t=$(seconds launch "$k" "$atrs" generate --map perlin --density 0.2 --length long --count 40 --seed 5 --out "$dir/gen_$k.json")
  same=$(cmp -s "$dir/gen_1.json" "$dir/gen_$k.json" && echo 1 || echo 0)
  echo "generate,$k,new,$t,$same,40 long instances" >> "$dir/scaling.csv"
  t=$(seconds launch "$k" "$atrs" evaluate "${sets[@]}" -m top,heuristic,atrs --policy data/models/atrs_policy.pt -o "$dir/eval_$k")
  echo "evaluate,$k,new,$t,$(same_results "$dir/eval_1/results.json" "$dir/eval_$k/results.json"),150 runs" >> "$dir/scaling.csv"
  t=$(LOG="$dir/train_$k.err" seconds launch "$k" "$atrs" train "${sets[@]}" -n "$episodes" -s 1 -o "$dir/train_$k")
  # "... rollouts R s for S decision steps, networks W s, U updates)": S and U, and the log's last row
  steps=$(grep -o 'for [0-9]* decision steps' "$dir/train_$k.err" | tail -1 | awk '{print $2}')
  updates=$(grep -o '[0-9]* updates)' "$dir/train_$k.err" | tail -1 | awk '{print $1}')
  tail -1 "$dir/train_$k/log.csv" | awk -F, -v k="$k" -v t="$t" -v n="$episodes" -v s="$steps" -v u="$updates" \
    '{printf "train,%s,new,%s,,%d episodes; %s decision steps; %s updates; rollout_s %s; network_s %s; final iteration_ratio %s\n", k, t, n, s, u, $14, $15, $7}' >> "$dir/scaling.csv"
done
if [ -n "${OLD:-}" ]; then
  for r in $(seq "$repeats"); do
    for which in old new; do
      bin=$atrs; [ "$which" = old ] && bin=$OLD
      rm -rf "$dir/cmp_gen.json" "$dir/cmp_eval" "$dir/cmp_train"
      echo "generate,1,$which,$(seconds "$bin" generate --map perlin --density 0.2 --length long --count 40 --seed 5 --out "$dir/cmp_gen.json"),,repeat $r" >> "$dir/scaling.csv"
      echo "evaluate,1,$which,$(seconds "$bin" evaluate "${sets[@]}" -m top,heuristic,atrs --policy data/models/atrs_policy.pt -o "$dir/cmp_eval"),,repeat $r" >> "$dir/scaling.csv"
      echo "train,1,$which,$(seconds "$bin" train "${sets[@]}" -n "$episodes" -s 1 -o "$dir/cmp_train"),,repeat $r" >> "$dir/scaling.csv"
    done
  done
fi
cat "$dir/scaling.csv"
if [ -x build/bench/atrs_bench_dist ]; then
  "${mpi[@]}" -np 2 build/bench/atrs_bench_dist 200 | tee "$dir/bench_dist.txt"
fi
