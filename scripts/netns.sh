#!/usr/bin/env bash
# Two test "hosts" on one machine: network namespaces joined by a veth pair (needs root and
# iproute2). The shore host carries the plant (or Qualisys), guidance, metrics and recorder; the
# vessel host the estimator and controller (scripts/run_4corner.sh --hosts SHORE,VESSEL).
#
#   scripts/netns.sh up [PREFIX]     create PREFIX_shore (10.231.0.1/24) and PREFIX_vessel
#                                    (10.231.0.2/24); prints "PREFIX_shore,PREFIX_vessel"
#   scripts/netns.sh down [PREFIX]   remove them (and the veth pair with them)
#   scripts/netns.sh stats [PREFIX]  bytes received on each side of the veth pair
#
# PREFIX defaults to csad (at most 8 characters: interface names are short).
set -euo pipefail
CMD="${1:-}"
P="${2:-csad}"
[ ${#P} -le 8 ] || { echo "netns: prefix '$P' is longer than 8 characters" >&2; exit 2; }
SHORE="${P}_shore"; VESSEL="${P}_vessel"
VS="${P}-s"; VV="${P}-v"
need() { command -v ip > /dev/null || { echo "netns: 'ip' (iproute2) not found" >&2; exit 2; }
         [ "$(id -u)" = 0 ] || { echo "netns: network namespaces need root" >&2; exit 2; }; }
step() { "$@" || { echo "netns: failed: $*" >&2; exit 1; }; }
case "$CMD" in
  up)
    need
    ip netns list | grep -qw "$SHORE" && { echo "netns: $SHORE exists (scripts/netns.sh down $P)" >&2; exit 2; }
    step ip netns add "$SHORE"
    step ip netns add "$VESSEL"
    step ip link add "$VS" type veth peer name "$VV"
    step ip link set "$VS" netns "$SHORE"
    step ip link set "$VV" netns "$VESSEL"
    for pair in "$SHORE $VS 10.231.0.1" "$VESSEL $VV 10.231.0.2"; do
      set -- $pair
      step ip -n "$1" addr add "$3/24" dev "$2"
      step ip -n "$1" link set "$2" up multicast on
      step ip -n "$1" link set lo up
      # DDS discovery is multicast (SPDP on 239.255.0.1): route it over the link
      step ip -n "$1" route add 224.0.0.0/4 dev "$2"
    done
    echo "$SHORE,$VESSEL"
    ;;
  down)
    need
    ip netns delete "$SHORE" 2>/dev/null || true
    ip netns delete "$VESSEL" 2>/dev/null || true
    ;;
  stats)
    need
    for pair in "$SHORE $VS" "$VESSEL $VV"; do
      set -- $pair
      echo "$1 $(ip -n "$1" -s -j link show "$2" | python3 -c 'import json,sys; s=json.load(sys.stdin)[0]["stats64"]; print(s["rx"]["bytes"], s["tx"]["bytes"])')"
    done
    ;;
  *) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
esac
