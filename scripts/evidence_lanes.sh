#!/usr/bin/env bash
# The claims' evidence runs at `small`, in two background lanes that share one queue
# (scripts/evidence_queue.txt). Each lane takes the next run that is neither DONE nor held by the
# other lane (flock on the run's .lane.lock), trains it to the end at one torch thread, then copies
# its light files (CSVs, config, env, log, camera path, DONE) to results/evidence/; a finished MOSER
# run is first re-scored under both evaluation protocols (rescore.csv). Killing a lane
# loses at most one checkpoint interval: the next start resumes every run from its checkpoint.
#
#   bash scripts/evidence_lanes.sh start [N] # N lanes (default 2), logs/lane1.log, logs/lane2.log
#   bash scripts/evidence_lanes.sh status    # each queued run: done / running / step reached
#   bash scripts/evidence_lanes.sh sync      # copy what every run has logged so far to results/evidence
#   bash scripts/evidence_lanes.sh drain     # each lane finishes the run it is on, then takes no other
#   bash scripts/evidence_lanes.sh rescore   # re-score finished MOSER runs here that lack rescore.csv
#   bash scripts/evidence_lanes.sh stop
#
# Run directories live in $EVIDENCE_RUNS (default /root/moser-evidence), outside the work tree,
# because checkpoints and replays (hundreds of MB a run) are not kept in git. On a fresh machine a
# run that had not finished starts again from step 0; its partial record in git stays until the
# new run passes it. A lane stops (and marks nothing) when `reproduce` cannot start at all.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${EVIDENCE_RUNS:-/root/moser-evidence}
QUEUE=scripts/evidence_queue.txt
KEEP="config.json env.json eval.csv train.csv log.txt camera_path.csv rescore.csv DONE FAILED"
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}

entries() { grep -v '^\s*#' "$QUEUE" | grep -v '^\s*$'; }
run_dir() { echo "$RUNS/$1/$2/small/$3/seed$4"; }
record_of() { echo "results/evidence/${1#"$RUNS"/}"; }  # a run dir's copy kept in git

sync_one() {  # run dir -> results/evidence/<method>/<task>/small/<variant>/seed<seed>
  local src=$1 dst; dst=$(record_of "$1")
  # An earlier, longer record of the same run (kept in git) stays until the new run passes it.
  if [ -f "$dst/eval.csv" ] && [ "$(wc -l <"$dst/eval.csv")" -gt "$(cat "$src/eval.csv" 2>/dev/null | wc -l)" ]; then
    echo "sync: kept $dst (its eval.csv is longer than $src's so far)"; return 0
  fi
  mkdir -p "$dst"
  for f in $KEEP; do [ -f "$src/$f" ] && cp -p "$src/$f" "$dst/$f.tmp" && mv "$dst/$f.tmp" "$dst/$f"; done
  return 0
}

# Score a finished run's checkpoint at the start pose too (`reproduce rescore`): checkpoints stay on
# this machine, rescore.csv goes to git (docs/moser.md, "Evaluation protocols"). A failure leaves the run done.
rescore_one() {
  local name=$1 dir=$2
  if .venv/bin/reproduce rescore "$dir" </dev/null >>"$dir/log.txt" 2>&1; then
    echo "$(date -u +%FT%TZ) $name: rescored $dir (rescore.csv: learned camera and start pose)"
  else
    echo "$(date -u +%FT%TZ) $name: rescore of $dir failed ($(tail -1 "$dir/log.txt")); the run stays done"
  fi
}

lane() {
  local name=$1
  while true; do
    local started=0
    while read -r method task variant seed overrides; do
      local dir; dir=$(run_dir "$method" "$task" "$variant" "$seed")
      if [ -f logs/lanes.drain ]; then echo "$(date -u +%FT%TZ) $name: drained (logs/lanes.drain): takes no more runs"; return 0; fi
      [ -f "$dir/DONE" ] && continue
      # A run finished on an earlier machine: its record is in git, its checkpoints are not here.
      [ -f "$(record_of "$dir")/DONE" ] && continue
      mkdir -p "$dir"
      exec 9>"$dir/.lane.lock"
      if ! flock -n 9; then exec 9>&-; continue; fi
      started=1
      echo "$(date -u +%FT%TZ) $name: $method $task $variant seed $seed"
      local kept; kept="$(record_of "$dir")/eval.csv"
      if [ ! -f "$dir/config.json" ] && [ -f "$kept" ]; then
        echo "$(date -u +%FT%TZ) $name: no checkpoint on this machine: starting from step 0" \
             "(the record in git reached step $(tail -1 "$kept" | cut -d, -f1) and stays until this run passes it)"
      fi
      # shellcheck disable=SC2086
      if .venv/bin/reproduce train --method "$method" --task "$task" --preset small --seed "$seed" threads=1 \
           $overrides --run-dir "$dir" </dev/null >>"$dir/log.txt" 2>&1; then
        echo "$(date -u +%FT%TZ) $name: done $dir"
        if [ "$method" = moser ]; then rescore_one "$name" "$dir"; fi
      elif [ ! -f "$dir/config.json" ]; then
        # The harness did not get as far as saving the config: the install is broken, not the run.
        # Stop here rather than mark every queued run failed.
        echo "$(date -u +%FT%TZ) $name: stopped: reproduce did not start ($(tail -1 "$dir/log.txt")); fix it and run start again"
        exec 9>&-; return 1
      else
        echo "$(date -u +%FT%TZ) $name: FAILED $dir (see $dir/log.txt)"; touch "$dir/.lane.failed"
      fi
      sync_one "$dir"
      exec 9>&-
      break  # re-read the queue: it may have grown
    done < <(entries | while read -r m t v s o; do [ -f "$(run_dir "$m" "$t" "$v" "$s")/.lane.failed" ] || echo "$m $t $v $s $o"; done)
    [ "$started" = 1 ] || { echo "$(date -u +%FT%TZ) $name: queue empty"; return 0; }
  done
}

case "${1:-}" in
  start)
    [ -x .venv/bin/reproduce ] || { echo "evidence lanes: .venv/bin/reproduce is missing: run 'bash scripts/setup.sh' first"; exit 1; }
    mkdir -p logs "$RUNS"; rm -f logs/lanes.drain
    for i in $(seq 1 "${2:-2}"); do
      n=lane$i
      if [ -f "logs/$n.pid" ] && kill -0 "$(cat "logs/$n.pid")" 2>/dev/null; then echo "$n already running"; continue; fi
      [ "$i" -gt 1 ] && sleep 20  # this lane must see the previous one's lock
      nohup bash "$0" _lane "$n" >>"logs/$n.log" 2>&1 &
      echo $! >"logs/$n.pid"; echo "$n started (pid $!, log logs/$n.log)"
    done ;;
  _lane) lane "$2" ;;
  drain) mkdir -p logs; touch logs/lanes.drain; echo "lanes drain: each finishes its run and takes no other (start clears it)" ;;
  stop)
    for n in lane1 lane2; do [ -f "logs/$n.pid" ] && kill -- "$(cat "logs/$n.pid")" 2>/dev/null && echo "$n stopped"; done
    pkill -f "reproduce train .*--run-dir $RUNS" || true ;;
  rescore)  # the finished MOSER runs on this machine without a rescore.csv (a lane from before, a failed one)
    entries | while read -r m t v s _; do
      d=$(run_dir "$m" "$t" "$v" "$s")
      if [ "$m" = moser ] && [ -f "$d/DONE" ] && [ ! -f "$d/rescore.csv" ]; then rescore_one rescore "$d"; sync_one "$d"; fi
    done; true ;;
  sync)
    entries | while read -r m t v s _; do d=$(run_dir "$m" "$t" "$v" "$s"); [ -f "$d/config.json" ] && sync_one "$d"; done; true ;;
  status)
    entries | while read -r m t v s _; do
      d=$(run_dir "$m" "$t" "$v" "$s"); state="queued"
      if [ -f "$d/DONE" ] || [ -f "$(record_of "$d")/DONE" ]; then state="done"; elif [ -f "$d/.lane.failed" ]; then state="failed ($d/log.txt)";
      elif [ -f "$d/eval.csv" ]; then state="at env step $(tail -1 "$d/eval.csv" | cut -d, -f1)"; fi
      printf '%-13s %-14s %-12s seed %s  %s\n' "$m" "$t" "$v" "$s" "$state"
    done ;;
  *) sed -n '2,/^set -euo/p' "$0" | sed '$d'; exit 2 ;;
esac
