#!/bin/bash
# Fast DDS shared-memory contention, as the introspection verbs made it before d782612 (a
# measurement for docs/testing.md's flakes table, not a test). Each round starts 22 `bento
# topic list` at once with the old environment (a copy of our local profile, range LOCALHOST,
# under which rmw_fastrtps adds shared memory), counts the verbs that printed a shared-memory error, hung (killed after
# 90 s) or failed, then checks that a fresh publisher and subscriber still talk (20 Hz, 10 s).
# With STALE=1 each round first kills six starting participants with SIGKILL (stale files).
# Runs in its own /dev/shm and network namespace, so nothing else on the host is touched.
#   sudo ROUNDS=15 [STALE=1] bash test/shm_contention.sh      # one line per round
set -u
root=$(cd "$(dirname "$0")/.." && pwd)
if [ -z "${IN_NS:-}" ]; then exec env IN_NS=1 unshare -m -n --propagation private bash "$0"; fi
mount -t tmpfs tmpfs /dev/shm && ip link set lo up
py=$root/.venv/bin/python
out=$(mktemp -d)
export ROS_DOMAIN_ID=7 ROS_LOG_DIR=$out/log ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
cp "$root/config/fastdds.xml" "$out/lab.xml"  # a copy: the verb keeps a profile not ours
talk='import rclpy, sys, time
from std_msgs.msg import String
rclpy.init(); n = rclpy.create_node("shm_" + sys.argv[1]); got = []
if sys.argv[1] == "pub":
    p = n.create_publisher(String, "shm_check", 10)
else:
    s = n.create_subscription(String, "shm_check", lambda m: got.append(1), 10)
end = time.monotonic() + (12 if sys.argv[1] == "pub" else 10)
while time.monotonic() < end:
    if sys.argv[1] == "pub":
        p.publish(String(data="x"))
    rclpy.spin_once(n, timeout_sec=0.05)
if sys.argv[1] == "sub":
    print(f"matched={s.get_publisher_count()} received={len(got)}")'
export FASTRTPS_DEFAULT_PROFILES_FILE=$root/config/fastdds.xml
for r in $(seq 1 "${ROUNDS:-10}"); do
  d=$out/r$r; mkdir -p "$d"
  if [ "${STALE:-0}" = 1 ]; then
    pids=""; exec 3>&2 2> /dev/null  # not bash's "Killed" notices
    for i in 1 2 3 4 5 6; do "$py" -c "$talk" pub > /dev/null 2>&1 & pids="$pids $!"; done
    for p in $pids; do sleep 0.$((RANDOM % 9 + 1)); kill -9 "$p"; done
    wait; exec 2>&3 3>&-
  fi
  for i in $(seq 1 22); do
    { FASTRTPS_DEFAULT_PROFILES_FILE=$out/lab.xml timeout -s KILL 90 "$root/.venv/bin/bento" topic list
      echo "rc=$?"; } > "$d/v$i.out" 2>&1 &
  done
  wait
  "$py" -c "$talk" pub > /dev/null 2>&1 & pub=$!
  pair=$("$py" -c "$talk" sub 2>&1 | tail -1); wait $pub
  echo "round $r load=$(cut -d' ' -f1 /proc/loadavg)" \
    "shm-errors=$(grep -l 'RTPS_TRANSPORT_SHM\|Failed init_port' "$d"/*.out | wc -l)" \
    "hung=$(grep -l 'rc=137' "$d"/*.out | wc -l) failed=$(grep -L 'rc=0' "$d"/*.out | wc -l)" \
    "shm-files=$(ls /dev/shm | wc -l) pair: $pair"
done
rm -rf "$out"
