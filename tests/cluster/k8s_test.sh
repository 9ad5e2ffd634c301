#!/bin/bash
# Checks tools/cluster/k8s_dataset.yaml against the Kubernetes API schema (no cluster needed):
# the shipped recipe must be valid, and copies with one planted mistake each (a wrong type, a
# value outside an enum, an unknown field) must be refused, so a pass means something.
#   usage: k8s_test.sh SOURCE_DIR NODE_MODULES_DIR
# Exit 0 pass, 1 fail, 77 skipped (no node, or tools/setup.sh did not install the validator;
# never under CI=true).
set -uo pipefail
src=${1:?source dir}
modules=${2:?node_modules dir}
recipe=$src/tools/cluster/k8s_dataset.yaml
validator=$src/tools/cluster/k8s_validate/validate.mjs
skip() {  # under CI (CI=true, tools/setup.sh done) a missing validator is a failure
  if [ "${CI:-}" = true ]; then echo "FAIL: $* (CI=true: this must not skip)"; exit 1; fi
  echo "SKIP: $*"
  exit 77
}
command -v node >/dev/null || skip "node not found (tools/setup.sh installs the validator with npm)"
[ -e "$modules/kubernetes-models/package.json" ] ||
  skip "$modules has no kubernetes-models (tools/setup.sh installs it with npm ci)"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0

expect() {  # expect STATUS FILE [TEXT]: the validator's status, and TEXT in its output
  local want=$1 file=$2 text=${3:-} got=0
  node "$validator" --modules "$modules" "$file" >"$tmp/out" 2>&1 || got=$?
  sed 's/^/  /' "$tmp/out"
  if [ "$got" -ne "$want" ] || { [ -n "$text" ] && ! grep -qF -- "$text" "$tmp/out"; }; then
    echo "FAIL: $(basename "$file"): validator exit $got (want $want)${text:+, output should name '$text'}"
    failures=$((failures + 1))
  fi
}

plant() {  # plant NAME SED_EXPRESSION: a copy of the recipe with one mistake
  sed "$2" "$recipe" >"$tmp/$1.yaml"
  if cmp -s "$recipe" "$tmp/$1.yaml"; then
    echo "FAIL: planting '$1' changed nothing (the recipe's text moved; update this test)"
    failures=$((failures + 1))
  fi
}

echo "the shipped recipe:"
expect 0 "$recipe"
[ "$(grep -c ': valid$' "$tmp/out")" -eq 2 ] ||
  { echo "FAIL: expected 2 valid documents (the Job and the CronJob)"; failures=$((failures + 1)); }
plant wrong_type 's/^\(  completions:\) [0-9]*/\1 "all"/'
plant bad_enum 's/completionMode: Indexed/completionMode: Indexd/'
plant unknown_field 's/^\(      \)restartPolicy: OnFailure/\1restartPolicy: OnFailure\n\1restartPolcy: Never/'
plant bad_cronjob 's/^\(  \)suspend: true/\1suspend: "yes"/'
echo "planted mistakes:"
expect 1 "$tmp/wrong_type.yaml" "spec/completions must be integer"
expect 1 "$tmp/bad_enum.yaml" "spec/completionMode must be equal to one of the allowed values"
expect 1 "$tmp/unknown_field.yaml" "/spec/template/spec/restartPolcy: unknown field"
expect 1 "$tmp/bad_cronjob.yaml" "spec/suspend must be boolean"
if [ "$failures" -gt 0 ]; then
  echo "k8s_test: $failures check(s) failed"
  exit 1
fi
echo "k8s_test: the recipe is valid and all 4 planted mistakes were refused"
