"""A long-running node's memory does not grow with peers that come and go.

On a feeding robot, short-lived DDS participants join and leave all day: a `feeding
clear-plate` or `feeding acquire` per plate, `ros2 topic echo`, a phone client. RustDDS
kept every departed participant's discovery announcements (up to 4096 per built-in topic)
and an index entry per writer, so every node grew by tens of KB per such peer (the 50-plate
soak, bench/SOAK.md). The workspace builds RustDDS with a fix
(third_party/rustdds/FEEDING_PATCH.md); this test is its check.

feeding-action-selector runs; `feeding-msg-probe echo` (one participant with a reader per
message type: about 40 endpoints announced) starts, is discovered, and exits cleanly, again
and again. The node's VmRSS after a warm-up is compared with its VmRSS after CHURNS more such
peers. Without the fix the growth was 41.7 KB per peer here (1252 KB over 30);
with it, it stays within allocator noise.
"""

import os
import re
import subprocess
import time
from pathlib import Path

from conftest import REPO_ROOT, wait_until

WARMUP = 8
CHURNS = 30
# Allowed growth over CHURNS peers: well under what a leak of ~1 KB per announced endpoint
# would give (30 peers x 40 endpoints x 1 KB = 1.2 MB), well above malloc's noise.
MAX_GROWTH_KB = 600


def rss_kb(pid: int) -> int:
    status = Path(f"/proc/{pid}/status").read_text()
    return int(re.search(r"VmRSS:\s+(\d+) kB", status).group(1))


def churn(bin_path, domain_id, n):
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    for _ in range(n):
        r = subprocess.run([str(bin_path("feeding-msg-probe")), "echo", "--duration", "1.0"],
                           capture_output=True, text=True, timeout=30, env=env, cwd=REPO_ROOT)
        assert r.returncode == 0 and "panicked" not in r.stderr, r.stderr[-3000:]


def settled_rss(pid: int) -> int:
    """The node's RSS once the last peer's departure has been processed (median of a few
    readings over 3 s: the node's own timers allocate and free)."""
    time.sleep(2.0)
    readings = []
    for _ in range(5):
        readings.append(rss_kb(pid))
        time.sleep(0.25)
    return sorted(readings)[len(readings) // 2]


def test_node_memory_is_flat_while_peers_come_and_go(launch, bin_path, domain_id):
    node = launch([bin_path("feeding-action-selector"), "--ros-args", "--params-file",
                   REPO_ROOT / "config/action_selector.yaml"], tag="selector")
    wait_until(lambda: "policy greedy" in node.stderr() or not node.running(), timeout=20, what="selector start")
    assert node.running(), node.describe()
    pid = node.popen.pid

    churn(bin_path, domain_id, WARMUP)
    before = settled_rss(pid)
    t0 = time.monotonic()
    churn(bin_path, domain_id, CHURNS)
    after = settled_rss(pid)
    elapsed = time.monotonic() - t0
    growth = after - before
    print(f"feeding-action-selector VmRSS {before} kB after {WARMUP} peers, {after} kB after {CHURNS} more "
          f"({growth:+d} kB, {growth / CHURNS:+.1f} kB per peer, {elapsed:.0f} s)")
    assert node.running(), node.describe()
    assert growth <= MAX_GROWTH_KB, (
        f"feeding-action-selector grew {growth} kB over {CHURNS} peers that joined and left "
        f"({growth / CHURNS:.1f} kB each): departed participants' discovery data is being kept")
