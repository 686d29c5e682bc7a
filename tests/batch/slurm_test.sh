#!/usr/bin/env bash
# End-to-end test of `facetween batch` on a real Slurm cluster: the single-node cluster of
# scripts/slurm_local.sh, started for the test in a temporary folder and stopped at its end.
#
#   bash tests/batch/slurm_test.sh BUILD_DIR SHARED_DIR
#
# BUILD_DIR holds bin/facetween (or FACETWEEN_CLI names the program); SHARED_DIR is the test data
# (faces/pairs, models/sfm). What it checks:
#   1. a plain local run of 8 pairs: `facetween batch M -o LOCAL --outputs sheet,report`, exit 0;
#   2. the same command as an `sbatch --array=0-3` (each task takes its shard from
#      SLURM_ARRAY_TASK_*), then `facetween batch --merge`, exit 0: each item once, no partial
#      folder left, index.jsonl all "done", each report.json equal to the local one but for the
#      timings and the version;
#   3. cancellation: a task scancel'ed as soon as it runs (and, when one is caught with an item
#      half written, the running tasks killed with SIGKILL), the array submitted again into the
#      same folder: it finishes the rest, and the result is again the local one.
# Exit 0 passed, 1 failed, 77 skipped (no Slurm cluster could be started here: not root, slurm-wlm
# or munge missing); under CI=true a cluster that cannot start is a failure. Takes a few minutes.
# For CTest: SKIP_RETURN_CODE 77, and a TIMEOUT of some 15 minutes (FACETWEEN_SLURM_TEST_TIMEOUT,
# default 600, bounds the wait for each array). FACETWEEN_TEST_KEEP=1 keeps the temporary folder
# (logs, outputs) also when the test passes; a failed test keeps it and says where.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
prog=slurm_test

if (($# != 2)); then
  echo "usage: bash tests/batch/slurm_test.sh BUILD_DIR SHARED_DIR" >&2
  exit 2
fi
build_dir=$(cd "$1" && pwd)
shared_dir=$(cd "$2" && pwd)
facetween="${FACETWEEN_CLI:-$build_dir/bin/facetween}"
python="${PYTHON:-python3}"
array_timeout="${FACETWEEN_SLURM_TEST_TIMEOUT:-600}"  # seconds for one array to leave the queue

say() { printf '%s: %s\n' "$prog" "$*"; }
fail() {
  printf '%s: FAIL: %s\n' "$prog" "$*" >&2
  exit 1
}

# The test's own Slurm and sharding environment only: not that of a job it may run inside.
for v in "${!SLURM_@}"; do unset "$v"; done
unset JOB_COMPLETION_INDEX

[ -x "$facetween" ] || fail "no facetween program at $facetween (build first, or set FACETWEEN_CLI)"
command -v "$python" >/dev/null || fail "$python not found (the checks of the outputs need it)"
pairs="$shared_dir/faces/pairs"
model="$shared_dir/models/sfm"
[ -d "$pairs" ] || fail "no photo pairs in $pairs"
[ -d "$model" ] || fail "no model files in $model"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/facetween-slurm-test.XXXXXX")
slurm_state="$tmp/slurm"
cluster_started=0
clean=0  # 1: remove the temporary folder at exit (passed, or skipped)
cleanup() {
  local rc=$?
  if ((cluster_started)); then
    "$root/scripts/slurm_local.sh" stop "$slurm_state" >"$tmp/slurm-stop.log" 2>&1 ||
      { echo "$prog: stopping the Slurm cluster failed:" >&2; cat "$tmp/slurm-stop.log" >&2; }
  fi
  if ((clean)) && [ "${FACETWEEN_TEST_KEEP:-0}" != 1 ]; then
    rm -rf "$tmp"
  else
    echo "$prog: the test's files (logs, outputs) are kept in $tmp" >&2
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# --- 1. The cluster: its own state folder and ports, stopped at exit. -----------------------
free_ports() {  # a port P with P and P+1 free (the controller's and the node's)
  "$python" - <<'EOF'
import random, socket
for _ in range(500):
    p = random.randrange(20000, 60000, 2)
    ok = True
    for q in (p, p + 1):
        s = socket.socket()
        try:
            s.bind(("", q))
        except OSError:
            ok = False
        finally:
            s.close()
    if ok:
        print(p)
        break
EOF
}
FACETWEEN_SLURM_PORT=$(free_ports)
[ -n "$FACETWEEN_SLURM_PORT" ] || fail "found no two free ports for the Slurm daemons"
export FACETWEEN_SLURM_PORT
cluster_started=1  # from here on, stop whatever part of it started
if ! "$root/scripts/slurm_local.sh" start "$slurm_state" >"$tmp/slurm-start.log" 2>&1; then
  cat "$tmp/slurm-start.log" >&2
  if [ "${CI:-}" = true ]; then
    fail "the local Slurm cluster (scripts/slurm_local.sh) did not start; under CI=true that is a failure"
  fi
  echo "$prog: SKIP: the local Slurm cluster (scripts/slurm_local.sh) cannot start here" >&2
  clean=1
  exit 77
fi
eval "$("$root/scripts/slurm_local.sh" env "$slurm_state")"
export SLURM_CONF
say "Slurm cluster running ($SLURM_CONF, port $FACETWEEN_SLURM_PORT)"

# --- 2. The manifest: 8 pairs, absolute paths. -------------------------------------------------
manifest="$tmp/manifest.csv"
{
  echo "name,a,b"
  for n in 001 005 006 021 025 042; do
    echo "london_$n,$pairs/london_${n}_neutral.jpg,$pairs/london_${n}_smile.jpg"
  done
  echo "sadtalker_A,$pairs/sadtalker_A_happy.png,$pairs/sadtalker_A_sad.png"
  echo "webcam_B,$pairs/webcam_B_neutral.jpg,$pairs/webcam_B_smile.jpg"
} >"$manifest"
while IFS=, read -r name a b; do
  [ "$name" = name ] && continue
  if [ ! -f "$a" ] || [ ! -f "$b" ]; then
    fail "manifest item $name: photo $a or $b missing in $pairs"
  fi
done <"$manifest"
items=8

# The one batch command of the test, for the local run and for every array task.
before_out=("$facetween" batch "$manifest")
after_out=(--outputs "sheet,report" --model "$model")

# The checks of an output folder against the local one (OUT LOCAL LABEL): item folders, partial
# folders, index.jsonl, report.json. Prints what differs; exit 1 when anything does.
cat >"$tmp/check_out.py" <<'EOF'
import json, os, sys

manifest, local, out, label = sys.argv[1:5]
names = [line.split(",")[0] for line in open(manifest).read().splitlines()[1:] if line.strip()]

# Keys that differ between two runs of the same items by design: timings, the program's version
# (it names the git revision), the OpenGL renderer, where and as which shard an item ran.
IGNORED = {"version", "gl_renderer", "renderer", "shard", "host", "hostname", "pid",
           "started", "finished", "started_at", "finished_at"}

def ignored(key):
    return key in IGNORED or key.startswith("timings") or key.endswith("_ms")

def norm(x):
    if isinstance(x, dict):
        return {k: norm(v) for k, v in x.items() if not ignored(k)}
    if isinstance(x, list):
        return [norm(v) for v in x]
    return x

def diffs(a, b, path="", found=None):
    found = [] if found is None else found
    if len(found) >= 8:
        return found
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                found.append(f"{path}/{k}: only in the {'local' if k in a else label} report")
            else:
                diffs(a[k], b[k], f"{path}/{k}", found)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (u, v) in enumerate(zip(a, b)):
            diffs(u, v, f"{path}[{i}]", found)
    elif a != b or type(a) is not type(b):
        found.append(f"{path}: local {json.dumps(a)[:80]}, {label} {json.dumps(b)[:80]}")
    return found

errors = []
entries = os.listdir(out)
partial = sorted(e for e in entries if e.startswith(".") and ".partial-" in e)
if partial:
    errors.append(f"partial folders left in {out}: {', '.join(partial)}")
dirs = sorted(e for e in entries if not e.startswith(".") and os.path.isdir(os.path.join(out, e)))
if dirs != sorted(names):
    extra = sorted(set(dirs) - set(names))
    missing = sorted(set(names) - set(dirs))
    errors.append(f"item folders in {out}: missing {missing or 'none'}, not in the manifest "
                  f"{extra or 'none'}")
for f in ("index.jsonl", "overview.png"):
    p = os.path.join(out, f)
    if not os.path.isfile(p) or os.path.getsize(p) == 0:
        errors.append(f"the merge wrote no {f} in {out}")

index_path = os.path.join(out, "index.jsonl")
if os.path.isfile(index_path):
    lines = [l for l in open(index_path).read().splitlines() if l.strip()]
    try:
        rows = [json.loads(l) for l in lines]
    except ValueError as e:
        rows = []
        errors.append(f"index.jsonl is not one JSON object a line: {e}")
    if rows:
        got = [r.get("name") for r in rows]
        if got != names:
            errors.append(f"index.jsonl names {got}, expected the manifest's {names}")
        not_done = [f"{r.get('name')}: {r.get('status')}" for r in rows if r.get("status") != "done"]
        if not_done:
            errors.append(f"index.jsonl items not done: {', '.join(not_done)}")

for name in names:
    item, ref = os.path.join(out, name), os.path.join(local, name)
    if not os.path.isdir(item):
        continue
    files = sorted(e for e in os.listdir(item) if not e.startswith("."))
    want = sorted(e for e in os.listdir(ref) if not e.startswith("."))
    if files != want:
        errors.append(f"{name}: files {files}, the local run wrote {want}")
    for f in ("report.json", "sheet.png"):
        p = os.path.join(item, f)
        if not os.path.isfile(p) or os.path.getsize(p) == 0:
            errors.append(f"{name}: no {f}")
    try:
        a = norm(json.load(open(os.path.join(ref, "report.json"))))
        b = norm(json.load(open(os.path.join(item, "report.json"))))
    except (OSError, ValueError) as e:
        errors.append(f"{name}: report.json unreadable: {e}")
        continue
    d = diffs(a, b)
    if d:
        errors.append(f"{name}: report.json differs from the local run's:\n    " + "\n    ".join(d))

if errors:
    print(f"{label}: " + f"\n{label}: ".join(errors))
    sys.exit(1)
print(f"{label}: {len(names)} items done, each once, reports equal to the local run's")
EOF

# The local reference must itself be complete and sound (LOCAL/NAME with report.json, sheet.png).
check_local() {
  "$python" - "$manifest" "$1" <<'EOF'
import os, sys
manifest, local = sys.argv[1:3]
names = [l.split(",")[0] for l in open(manifest).read().splitlines()[1:] if l.strip()]
bad = [n for n in names
       if not all(os.path.isfile(os.path.join(local, n, f)) for f in ("report.json", "sheet.png"))]
partial = [e for e in os.listdir(local) if e.startswith(".") and ".partial-" in e]
if bad or partial:
    print(f"local run: items without report.json and sheet.png: {bad}; partial folders: {partial}")
    sys.exit(1)
EOF
}

# --- 3. The plain local run. ---------------------------------------------------------------------
local_out="$tmp/LOCAL"
t0=$SECONDS
rc=0
"${before_out[@]}" -o "$local_out" "${after_out[@]}" >"$tmp/local.log" 2>&1 || rc=$?
if ((rc != 0)); then
  tail -n 30 "$tmp/local.log" >&2
  fail "the local run (facetween batch $manifest -o $local_out --outputs sheet,report) exited $rc, expected 0"
fi
check_local "$local_out" || fail "the local run's output is incomplete"
local_s=$((SECONDS - t0))
say "local run: $items items in ${local_s} s"

# --- Slurm helpers. ------------------------------------------------------------------------------
mkdir -p "$tmp/logs"
job_script="$tmp/batch_job.sh"
{
  cat <<'EOF'
#!/usr/bin/env bash
# One task of the array (OUT as $1): facetween batch takes its shard from SLURM_ARRAY_TASK_*.
set -euo pipefail
echo "task $SLURM_ARRAY_TASK_ID (of $SLURM_ARRAY_TASK_COUNT) on $(hostname -s), job $SLURM_JOB_ID"
EOF
  # shellcheck disable=SC2016  # "$1" is the job script's
  printf 'exec %s -o "$1" %s\n' "$(printf '%q ' "${before_out[@]}")" "$(printf '%q ' "${after_out[@]}")"
} >"$job_script"
chmod +x "$job_script"

submit() {  # submit OUT LABEL: the array job's id
  local id
  id=$(sbatch --parsable --array=0-3 --cpus-per-task=1 --job-name="ft-$2" --chdir="$tmp" \
              --output="$tmp/logs/$2_%A_%a.out" "$job_script" "$1") ||
    fail "sbatch of the $2 array failed"
  id=${id%%;*}
  [[ "$id" =~ ^[0-9]+$ ]] || fail "sbatch --parsable answered '$id', not a job id"
  echo "$id"
}

in_queue() {  # in_queue JOB: 0 while any task of the array is pending, running or completing
  local q tries=0
  until q=$(squeue -h -o '%i' 2>"$tmp/squeue.err"); do
    tries=$((tries + 1))
    ((tries < 20)) || fail "squeue keeps failing: $(cat "$tmp/squeue.err")"
    sleep 1
  done
  grep -qE "^$1(_|\$)" <<<"$q"
}

wait_array() {  # wait_array JOB LABEL
  local deadline=$((SECONDS + array_timeout))
  while in_queue "$1"; do
    if ((SECONDS >= deadline)); then
      squeue -o '%i %T %M %R' >&2 || true
      fail "$2: array job $1 still in the queue after ${array_timeout} s"
    fi
    sleep 1
  done
}

task_states() {  # task_states JOB: "TASK STATE EXITCODE" a line, for the tasks Slurm still lists
  scontrol show job -o "$1" 2>/dev/null |
    sed -n 's/.*ArrayTaskId=\([0-9]*\).*JobState=\([A-Z_]*\).*ExitCode=\([0-9:]*\).*/\1 \2 \3/p' |
    sort -n
}

show_task_logs() {  # show_task_logs LABEL JOB
  local f
  for f in "$tmp/logs/$1_$2"_*.out; do
    [ -f "$f" ] || continue
    printf -- '--- %s\n' "$f" >&2
    tail -n 15 "$f" >&2
  done
}

all_completed() {  # all_completed JOB LABEL: every task COMPLETED with exit code 0
  local states bad
  states=$(task_states "$1")
  [ -n "$states" ] || { say "$2: (Slurm no longer lists the tasks of job $1)"; return 0; }
  bad=$(awk '$2 != "COMPLETED" || $3 != "0:0"' <<<"$states")
  if [ -n "$bad" ]; then
    show_task_logs "$2" "$1"
    fail "$2: array tasks of job $1 that did not complete with exit 0 (task state exit:signal): $(tr '\n' ';' <<<"$bad")"
  fi
}

merge() {  # merge OUT LABEL EXPECTED_RC
  local rc=0
  "$facetween" batch --merge "$1" >"$tmp/merge-$2.log" 2>&1 || rc=$?
  if ((rc != $3)); then
    tail -n 20 "$tmp/merge-$2.log" >&2
    fail "$2: facetween batch --merge $1 exited $rc, expected $3"
  fi
}

check_out() {  # check_out OUT LABEL
  "$python" "$tmp/check_out.py" "$manifest" "$local_out" "$1" "$2" ||
    fail "$2: the merged output in $1 is not the local run's (above)"
}

finish_array() {  # finish_array JOB OUT LABEL: waits, checks every task, merges, compares
  wait_array "$1" "$3"
  all_completed "$1" "$3"
  merge "$2" "$3" 0
  check_out "$2" "$3"
}

# --- 4. The array. --------------------------------------------------------------------------------
slurm_out="$tmp/OUT_SLURM"
t0=$SECONDS
job=$(submit "$slurm_out" slurm)
say "slurm: submitted array job $job (tasks 0-3)"
finish_array "$job" "$slurm_out" slurm
slurm_s=$((SECONDS - t0))
say "slurm: array of 4 tasks in ${slurm_s} s, merged"

# --- 5. Cancellation and the rerun. -----------------------------------------------------------
cancel_out="$tmp/OUT_CANCEL"
t0=$SECONDS
job=$(submit "$cancel_out" cancel)
say "cancel: submitted array job $job"
deadline=$((SECONDS + array_timeout))
task=""
while [ -z "$task" ]; do
  task=$(squeue -h -t R -j "$job" -o '%i' 2>/dev/null | grep -m1 -E "^${job}_[0-9]+\$" || true)
  [ -n "$task" ] && break
  in_queue "$job" || fail "cancel: array job $job finished before any of its tasks was seen running"
  ((SECONDS < deadline)) || fail "cancel: no task of array job $job running after ${array_timeout} s"
  sleep 0.2
done
scancel "$task" || fail "cancel: scancel $task failed"
say "cancel: scancel $task (running)"

# If a task is caught with an item half written (a .NAME.partial-* folder), SIGKILL the running
# tasks: a killed run's partial folder is what the rerun must clean up.
killed=""
deadline=$((SECONDS + 60))
while in_queue "$job" && ((SECONDS < deadline)); do
  if compgen -G "$cancel_out/.*.partial-*" >/dev/null; then
    running=$(squeue -h -t R -j "$job" -o '%i' 2>/dev/null | grep -E "^${job}_[0-9]+\$" || true)
    if [ -n "$running" ]; then
      # --batch --signal=KILL: SIGKILL to the batch step itself (facetween, exec'ed by the job
      # script); --full or no option would cancel the task with SIGTERM first.
      # shellcheck disable=SC2086  # one task id a word
      scancel --batch --signal=KILL $running || true
      killed=$(tr '\n' ' ' <<<"$running")
      break
    fi
  fi
  sleep 0.1
done
[ -n "$killed" ] && say "cancel: SIGKILL to ${killed% } (running, an item half written)"
wait_array "$job" cancel
states=$(task_states "$job")
say "cancel: first pass done (task state exit:signal): $(tr '\n' ';' <<<"$states")"
if ! grep -qE "^${task#*_} CANCELLED" <<<"$states" && [ -n "$states" ]; then
  fail "cancel: task $task is not CANCELLED after scancel"
fi
stale=$(compgen -G "$cancel_out/.*.partial-*" | wc -l || true)
done_before=$(compgen -G "$cancel_out/*/report.json" | wc -l || true)
say "cancel: after the first pass $done_before of $items items done, $stale partial folder(s) left"
# The merge of an unfinished output says so: exit 7, the missing items "pending" or "failed".
if ((done_before < items)); then
  merge "$cancel_out" cancel-partial 7
else
  say "cancel: (the cancelled task had finished its items; nothing was left to resume)"
fi

job2=$(submit "$cancel_out" cancel)
say "cancel: submitted the same array again: job $job2"
finish_array "$job2" "$cancel_out" cancel
cancel_s=$((SECONDS - t0))
say "cancel: resumed and merged in ${cancel_s} s"

# --- 6. Summary. ----------------------------------------------------------------------------------
clean=1
say "PASS: $items items; local ${local_s} s; Slurm array ${slurm_s} s; cancelled ($task${killed:+, killed ${killed% }}) and resumed ${cancel_s} s"
