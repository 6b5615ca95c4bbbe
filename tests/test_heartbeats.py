"""Heartbeats: a node that just started beats FAST times a period, so work reaches it
while discovery settles, then once a period; a node whose executor is blocked by long
callbacks beats on time, so it is never taken for gone while it works; and a reader
hears beats whatever its own executor is doing; a woken heartbeat goes at once, though
not sooner than EARLY_GAP after the last."""
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from ros_helpers import key, signed

from vsr_msgs.msg import Heartbeat
from vsr_msgs_py import topics
from vsr_msgs_py.heartbeats import EARLY_GAP, FAST, Servers, send_heartbeats
from vsr_msgs_py.trust import Trust

BLOCKED = 5.0                # seconds the busy node's executor is blocked at a time
TOPIC = "/test/heartbeats"


def test_a_node_whose_executor_is_blocked_beats_every_period(ros_context):
    """Beats go from a thread of their own: callbacks that block the node's executor for
    5 s at a time (a long episode, a slow BO step) do not delay them."""
    sender = rclpy.create_node("busy", context=ros_context)
    send_heartbeats(sender, Trust(sender, key()), TOPIC, "/busy/evaluate_episode", lambda: 1)
    sender.create_timer(0.05, lambda: time.sleep(BLOCKED))
    listener = rclpy.create_node("listener", context=ros_context)
    heard = []
    listener.create_subscription(Heartbeat, TOPIC, lambda msg: heard.append(time.monotonic()), topics.HEARTBEAT_QOS)
    busy, idle = SingleThreadedExecutor(context=ros_context), SingleThreadedExecutor(context=ros_context)
    busy.add_node(sender)
    idle.add_node(listener)
    threading.Thread(target=idle.spin, daemon=True).start()
    try:
        end = time.monotonic() + 2 * BLOCKED
        while time.monotonic() < end:
            busy.spin_once(timeout_sec=0.1)
    finally:
        busy.shutdown()
        idle.shutdown()
    assert len(heard) >= 2 * BLOCKED / topics.HEARTBEAT_PERIOD - 1
    assert max(np.diff(heard + [end])) < 2 * topics.HEARTBEAT_PERIOD


def test_a_new_node_beats_fast_in_its_first_period_only(ros_context):
    listener = rclpy.create_node("listener", context=ros_context)
    heard = []
    listener.create_subscription(Heartbeat, TOPIC, lambda msg: heard.append(time.monotonic()), topics.HEARTBEAT_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(listener)
    sender = rclpy.create_node("new", context=ros_context)
    executor.add_node(sender)
    started = time.monotonic()
    send_heartbeats(sender, Trust(sender, key()), TOPIC, "/new/evaluate_episode", lambda: 0)
    try:
        while time.monotonic() < started + 4 * topics.HEARTBEAT_PERIOD:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
    first = [t for t in heard if t < started + topics.HEARTBEAT_PERIOD]
    later = [t for t in heard if t >= started + 1.5 * topics.HEARTBEAT_PERIOD]
    assert len(first) >= FAST - 2            # the first may go before the listener is matched
    assert 2 <= len(later) <= 3              # 2.5 periods at one beat a period


def test_a_woken_heartbeat_goes_at_once_but_not_sooner_than_the_gap(ros_context):
    listener = rclpy.create_node("listener", context=ros_context)
    heard = []
    listener.create_subscription(Heartbeat, TOPIC, lambda msg: heard.append((time.monotonic(), msg.load)),
                                 topics.HEARTBEAT_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(listener)
    sender = rclpy.create_node("woken", context=ros_context)
    load, wake = [0], threading.Event()
    send_heartbeats(sender, Trust(sender, key()), TOPIC, "/woken/learn", lambda: load[0], wake)
    try:
        end = time.monotonic() + 2 * topics.HEARTBEAT_PERIOD           # past the fast first period
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        beats = len(heard)
        while len(heard) == beats:                                      # just after a beat: the next
            executor.spin_once(timeout_sec=0.01)                        # of its own is a period away
        first = time.monotonic()
        for told in (5, 6, 7):                                          # woken three times at once
            load[0] = told
            wake.set()
            end = time.monotonic() + EARLY_GAP / 4
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.01)
        woken = time.monotonic()
        while time.monotonic() < woken + topics.HEARTBEAT_PERIOD / 2:
            executor.spin_once(timeout_sec=0.01)
    finally:
        executor.shutdown()
    told_at = min(t for t, told in heard if told == 7)
    assert told_at < woken + EARLY_GAP + 0.2, heard                  # well before the next period
    after = [t for t, _ in heard if t > first]
    assert len(after) <= 3 and all(b - a > EARLY_GAP / 2 for a, b in zip(after, after[1:])), heard


def test_only_signed_heartbeats_of_valid_names_are_heard(ros_context):
    node = rclpy.create_node("servers", context=ros_context)
    servers = Servers(node, Trust(node, key()), TOPIC)
    publisher = node.create_publisher(Heartbeat, TOPIC, topics.HEARTBEAT_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    beats = [Heartbeat(server="/unsigned/learn")] + [signed(Heartbeat(server=name)) for name in (
        "bad name!", "", "123abc", "/" + "x" * 250, "relative/learn", "/good/learn")]
    tampered = signed(Heartbeat(server="/tampered/learn"))
    tampered.load = 3
    try:
        deadline = time.monotonic() + 10
        while "/good/learn" not in servers.alive() and time.monotonic() < deadline:
            for beat in beats + [tampered]:          # one at a time: best effort keeps 5
                publisher.publish(beat)
                executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
    assert servers.alive() == {"/good/learn"}


def test_a_replayed_heartbeat_keeps_no_node_alive_and_a_new_boot_is_a_restart(ros_context):
    node = rclpy.create_node("replays", context=ros_context)
    servers = Servers(node, Trust(node, key()), TOPIC)
    servers._heard(Heartbeat(server="/a/learn", boot=7, sequence=1))
    servers._heard(Heartbeat(server="/a/learn", boot=7, sequence=2))
    assert servers.restarted() == set()
    for replay in (Heartbeat(server="/a/learn", boot=7, sequence=2), Heartbeat(server="/a/learn", boot=7, sequence=1)):
        with pytest.raises(ValueError, match="heard before"):
            servers._heard(replay)
    servers._heard(Heartbeat(server="/a/learn", boot=8, sequence=1))          # the node started again
    assert servers.restarted() == {"/a/learn"} and servers.restarted() == set()     # told once
    with pytest.raises(ValueError, match="heard before"):
        servers._heard(Heartbeat(server="/a/learn", boot=7, sequence=3))      # its old life, replayed
    assert servers.alive() == {"/a/learn"}


def test_a_reader_whose_executor_never_runs_still_hears_every_beat(ros_context):
    """The table is kept by a thread of its own: a reader whose executor does not run for
    longer than the timeout (a CPU-starved manager fell behind 32 workers' beats) still
    finds a live node alive, and a node it never heard of is not."""
    reader = rclpy.create_node("starved_reader", context=ros_context)
    servers = Servers(reader, Trust(reader, key()), TOPIC)
    sender = rclpy.create_node("alive_sender", context=ros_context)     # beats from its thread: no executor
    send_heartbeats(sender, Trust(sender, key()), TOPIC, "/alive/learn", lambda: 0)
    time.sleep(topics.HEARTBEAT_TIMEOUT + 2)
    assert servers.alive() == {"/alive/learn"}
