"""Events of acknowledged writes survive SIGKILL in order; robot telemetry loses at most one history interval."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

from semantic_twin.world import World

HZ = 10.0
CHILD = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from semantic_twin.world import World
    world = World.open(Path(sys.argv[1]), robot_history_hz=float(sys.argv[2]))
    world.load_bundled_scene("paper_lab")
    print("ready", flush=True)
    t0, i = time.time() + 1000.0, 0  # the robot clock runs ahead of every server-clock event
    while True:
        if i % 5 == 0:
            world.move("paper_lab", "apple", {"x": 2.9 + 0.0001 * i, "y": -3.3, "z": 0.75})
            print(f"object {i} {world.events('paper_lab', after=0)[-1].seq}", flush=True)
        t = t0 + 0.01 * i  # 100 Hz of telemetry (robot clock)
        world.set_robot_state("paper_lab", "tiago", {"time": t, "joints": {"head_1_joint": 0.001 * (i % 1000)}})
        print(f"robot {i} {t!r}", flush=True)
        i += 1
""")


def test_acknowledged_events_survive_sigkill_and_telemetry_loses_at_most_one_interval(tmp_path: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(tmp_path), str(HZ)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "ready"
    objects: list[tuple[int, int]] = []  # (i, seq) of acknowledged object moves
    last_robot = 0.0
    for line in proc.stdout:
        kind, i, value = line.split()
        if kind == "object":
            objects.append((int(i), int(value)))
        else:
            last_robot = float(value)
        if len(objects) >= 60:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    world = World.open(tmp_path, robot_history_hz=HZ)
    events = world.events("paper_lab")
    seqs = [e.seq for e in events]
    assert seqs == sorted(set(seqs))  # none reordered, none twice
    by_seq = {e.seq: e for e in events}
    for i, seq in objects:  # none lost: every acknowledged move is there, with what it wrote
        assert by_seq[seq].source == "python"
        assert by_seq[seq].objects["apple"].pose.x == 2.9 + 0.0001 * i
    # Telemetry: messages between history samples are live only (not written), so the robot's state and its
    # history lag the last acknowledged message by at most one history interval.
    state = world.robot_state("paper_lab", "tiago")
    assert last_robot - state.time <= 1.0 / HZ
    samples = [e.time for e in events if e.source == "robot"]
    assert last_robot - samples[-1] <= 1.0 / HZ
    assert all(b - a <= 1.0 / HZ + 1e-9 for a, b in zip(samples, samples[1:]))  # at least HZ throughout
    # Writing on continues the sequence.
    world.move("paper_lab", "apple", {"x": 2.8, "y": -3.3, "z": 0.75})
    assert world.events("paper_lab")[-1].seq > max(seqs)
    world.close()


LIVE_ONLY_CHILD = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from semantic_twin.world import World
    world = World.open(Path(sys.argv[1]), robot_history_hz=10.0)
    world.load_bundled_scene("paper_lab")
    sub = world.subscribe("paper_lab")  # every event published, live-only ones too
    t0 = time.time()
    for i in range(25):  # 100 Hz of telemetry: the last messages come between two 10 Hz history samples
        world.set_robot_state("paper_lab", "tiago", {"time": t0 + 0.01 * i, "joints": {"head_1_joint": 0.01 * i}})
    events = sub.drain()
    print(max(e.seq for e in events), events[-1].stored, flush=True)
    time.sleep(600)
""")


def test_a_kill_never_reuses_the_seq_of_a_live_only_event(tmp_path: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-c", LIVE_ONLY_CHILD, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    published, last_stored = proc.stdout.readline().split()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    world = World.open(tmp_path)
    assert last_stored == "False"  # the last event was live-only: published, never written
    assert world.events("paper_lab")[-1].seq < int(published)
    world.move("paper_lab", "apple", {"x": 2.8, "y": -3.3, "z": 0.75})
    assert world.events("paper_lab")[-1].seq > int(published)
    world.close()
