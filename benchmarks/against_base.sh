#!/usr/bin/env bash
# The default run's wall time and the test suite's seconds of two checkouts measured in alternation on
# one machine, so that both see the same phase of a machine whose speed drifts over the hours (the
# project's 2-core VM runs everything 1.3-2.4x slower in some hours than in others):
#
#   bash benchmarks/against_base.sh BASE CUR startup|suite ROUNDS > out.csv
#
# BASE and CUR are checkouts, each with its own .venv (python3 -m venv D/.venv && D/.venv/bin/pip
# install -e "D[dev]"), e.g. BASE at 0fa52df, the state in which issue 15 was filed. Each round runs
# BASE then CUR:
#   startup  `python scripts/train.py progress=false out=<tmp> name=r` (the default run; a checkout
#            with a persistent compilation cache uses its own, fresh at round 1, so round 1 is cold)
#   suite    the checkout's README test command (`python -m pytest -q -n 2`, plus `--dist loadgroup`
#            where its README has it), each in a fresh cache home (XDG_CACHE_HOME, WFJAX_CACHE), as on
#            a fresh machine
# and prints CSV rows: round,checkout,commit,what,seconds,detail (seconds: `/usr/bin/time` wall for
# startup, pytest's own "in N s" for suite; detail: pytest's summary line, or the exit code).
set -uo pipefail
base=$(cd "$1" && pwd); cur=$(cd "$2" && pwd); what=$3; rounds=${4:-2}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/xla-base" "$tmp/xla-cur"
echo "round,checkout,commit,what,seconds,detail"
for r in $(seq 1 "$rounds"); do
  for side in base cur; do
    dir=${!side}; commit=$(git -C "$dir" rev-parse --short HEAD); py="$dir/.venv/bin/python"
    case "$what" in
    startup)
      rm -rf "$tmp/run"
      (cd "$dir" && XDG_CACHE_HOME="$tmp/xla-$side" WFJAX_CACHE="$tmp/xla-$side/wfjax" /usr/bin/time -o "$tmp/t" \
        -f "%e" "$py" scripts/train.py progress=false out="$tmp/run" name=r > "$tmp/log" 2>&1)
      rc=$?; echo "$r,$side,$commit,startup,$(tail -1 "$tmp/t"),exit $rc"
      ;;
    suite)
      args=(-q -n 2); grep -q "loadgroup" "$dir/README.md" && args+=(--dist loadgroup)
      rm -rf "$dir/.pytest_cache" "$tmp/home"; mkdir -p "$tmp/home"
      line=$(cd "$dir" && XDG_CACHE_HOME="$tmp/home" WFJAX_CACHE="$tmp/home/wfjax" "$py" -m pytest "${args[@]}" 2>&1 | tail -1)
      s=$(echo "$line" | sed -nE 's/.* in ([0-9.]+)s.*/\1/p')
      echo "$r,$side,$commit,suite,$s,\"$line\""
      ;;
    *) echo "usage: against_base.sh BASE CUR startup|suite ROUNDS" >&2; exit 2 ;;
    esac
  done
done
