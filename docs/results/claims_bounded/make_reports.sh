#!/usr/bin/env bash
# Rebuild the combined claims reports of docs/results.md section 2 ("At 10 seeds per cell on the
# bounded twin") from the results files in docs/results/. Each report compares cells of several
# results files that ran the same seeds on the same twin (`franka-icem report --group-by task`);
# a report whose results file does not exist yet is skipped, and a cell without rows yet is
# left out, each with a message.
#
#   docs/results/claims_bounded/make_reports.sh      (from the repository root)
set -euo pipefail
cd "$(dirname "$0")/../../.."
R=docs/results
OUT=$R/claims_bounded
FI=${FRANKA_ICEM:-franka-icem}

report() {  # report NAME TASK|all BASELINE "FILE ..." CELL...
    local name=$1 task=$2 baseline=$3 files=$4
    shift 4
    local f paths=() args=()
    for f in $files; do
        if [[ ! -f $R/$f ]]; then
            echo "skip $name: $R/$f does not exist yet" >&2
            return 0
        fi
        paths+=("$R/$f")
    done
    args+=("${paths[@]}")
    # the cells that have rows yet (a pre-registered cell that has not run is left out, said)
    local label
    for label in "$@"; do
        if python3 - "$label" "$task" "${paths[@]}" <<'PY'
import csv, sys
label, task = sys.argv[1:3]
sys.exit(0 if any(row["label"] == label and task in ("all", row["task"])
                  for path in sys.argv[3:] for row in csv.DictReader(open(path))) else 1)
PY
        then args+=(--cell "$label")
        else echo "$name: no rows for cell '$label' yet" >&2
        fi
    done
    if (( ${#args[@]} - ${#paths[@]} < 4 )); then  # fewer than two cells: nothing to compare
        echo "skip $name: fewer than two of its cells have rows" >&2
        return 0
    fi
    [[ $task == all ]] || args+=(--task "$task")
    "$FI" report "${args[@]}" --group-by task --baseline "$baseline" --no-figures -o "$OUT/$name"
}

# TL and RR against plain iCEM (dense) on stack and shelf2.
report tl_rr all "iCEM" "ablation_tl_rr_bounded.csv pipeline_all_tasks.csv matched_transfer.csv" \
    "iCEM" "iCEM+TL" "iCEM+RR (paper)" "iCEM+TL+RR (paper)" "iCEM+RR (staged)" \
    "iCEM, N = 40" "iCEM+TL (staged)"
# TL on top of the staged RR.
report tl_over_rr all "iCEM+RR (staged)" "ablation_tl_rr_bounded.csv pipeline_all_tasks.csv" \
    "iCEM+RR (staged)" "iCEM+TL (staged)"
# Slide: the planners and TL from Push (main_result).
report slide slide "iCEM" "main_result_bounded.csv" "RS" "CEM" "iCEM" "iCEM+TL"
# Upstream task (paper Fig. Ablation1), one reference per task.
report upstream_stack stack "iCEM, N = 40" \
    "ablation_upstream_bounded.csv matched_transfer.csv pipeline_all_tasks.csv" \
    "iCEM, N = 40" "iCEM+TL (staged)" "iCEM+TL <- push" "iCEM+TL <- slide"
report upstream_slide slide "iCEM" "ablation_upstream_bounded.csv main_result_bounded.csv" \
    "iCEM" "iCEM+TL" "iCEM+TL <- pick_and_place"
# Sample size (paper Fig. Ablation2b): N = 40 is the stack pipeline row / main_result's slide TL.
report samples_stack stack "iCEM+TL (staged)" "ablation_samples_bounded.csv pipeline_all_tasks.csv" \
    "iCEM+TL (staged)" "N = 100" "N = 300"
report samples_slide slide "iCEM+TL" "ablation_samples_bounded.csv main_result_bounded.csv" \
    "iCEM+TL" "N = 100" "N = 300"
# Elite size (paper Fig. Ablation2c): K = 20 is ablation_samples' N = 100 (stack), N = 300 (slide).
report elites_stack stack "N = 100" "ablation_elites_bounded.csv ablation_samples_bounded.csv" \
    "N = 100" "K = 10" "K = 40"
report elites_slide slide "N = 300" "ablation_elites_bounded.csv ablation_samples_bounded.csv" \
    "N = 300" "K = 10" "K = 40"
