#!/usr/bin/env bash
# Every evaluation behind docs/MODEL.md's table, for one row:
#   docs/eval/run.sh ROW "PLANNER ARGS" EPISODES [SPLIT_EPISODES] [SUITE_AT_6_AND_8]
# e.g. docs/eval/run.sh model-state "--planner model --policy strict" 100 50
#      docs/eval/run.sh model-default "--planner model --policy default" 100 50
#      docs/eval/run.sh model-noref "--planner model --checkpoint runs/v3-noref --policy strict" 50 30 tamp
# (rows measured before the episode loop had policies ran what is now --policy strict; their
# reports carry no "policy" field and read as strict)
# Reports land in docs/eval/ROW/<split>-<objects>.json; `python -m tasks.table docs/eval`
# turns them into the table.
set -euo pipefail
row=$1 planner=$2 episodes=$3 split_episodes=${4:-$3} suite_many=${5:-all}
out=docs/eval/$row
mkdir -p "$out"
run() {  # split objects episodes suite
  echo "== $row: split $1, objects $2, $3 episodes/task, suite $4" >&2
  # shellcheck disable=SC2086
  tabletalk eval $planner --suite "$4" --split "$1" --objects "$2" --episodes "$3" --json \
    > "$out/$1-$2.json.tmp"
  mv "$out/$1-$2.json.tmp" "$out/$1-$2.json"
}
run test 3-5 "$episodes" all
for objects in 6 8; do run test "$objects" "$episodes" "$suite_many"; done
for split in color paraphrase disturb; do run "$split" 3-5 "$split_episodes" all; done
