#!/usr/bin/env bash
# Runs one command inside a fresh network namespace that has only loopback
# (with multicast on), so DDS discovery never reaches a real interface.
# Usage: launch_scripts/netns_run.sh CMD [ARGS...]
# The namespace is removed when the command ends, whatever its exit status.
set -euo pipefail
if [[ $# -lt 1 ]]; then
  echo "usage: $0 CMD [ARGS...]" >&2
  exit 2
fi
if [[ $(id -u) -ne 0 ]]; then
  echo "netns_run.sh: creating a network namespace needs root (ip netns add)" >&2
  exit 2
fi
NS="feeding_$$_${RANDOM}"
ip netns add "$NS"
cleanup() { ip netns del "$NS" 2>/dev/null || true; }
trap cleanup EXIT
ip netns exec "$NS" ip link set lo up
ip netns exec "$NS" ip link set lo multicast on
# A multicast route on lo, so DDS SPDP packets go out of loopback.
ip netns exec "$NS" ip route add 224.0.0.0/4 dev lo 2>/dev/null || true
set +e
ip netns exec "$NS" "$@"
rc=$?
set -e
exit $rc
