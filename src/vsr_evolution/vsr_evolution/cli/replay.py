"""vsr-replay: a recorded run again, from its bag alone.

  play BAG    republishes the recorded messages on their topics, with their QoS and
              their recorded timing (--rate 2 plays twice as fast; a pause of more than
              5 s, such as a resumed run's downtime, is played as 5 s), for other
              nodes, tools or a new recorder.
  robot BAG   rebuilds one robot (body and learned brain) of a generation, runs its
              best episode again in Evolution Gym, checks it gives the recorded q bit
              for bit, and with --render draws it (GIF, or MP4 with ffmpeg), headless.
"""
import argparse
import sys
import time
from pathlib import Path

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from vsr_evolution.core.runlog import read_run
from vsr_learner.job import LearningJob, episode_task
from vsr_sim.episode import Arena

MAX_PAUSE = 5.0              # seconds: a longer pause in a recording (a resumed run's downtime) is played as this
ACK_TIMEOUT = 5.0            # seconds play waits, at its end, for subscribers to take what it published
KEPT = 1000                  # messages a publisher keeps for late subscribers (a generation's results)


def replay_robot(options) -> int:
    log = read_run(options.bag, options.run, results="brains")
    if options.best:                                   # the robot of q*: the best of its generation
        options.generation, options.rank = log.best[0], 0
    elif options.generation is None:
        raise ValueError("say which robot: --generation G [--rank K], or --best")
    body, result = log.robot(options.generation, options.rank)
    config = log.config
    job = LearningJob(options.generation, result.robot, body, config.make_task(options.generation),
                      seed=config.seed, catch_per_episode=config.catch_per_episode)
    task = episode_task(job, result.best_index)
    trace = [] if options.render else None
    q = Arena(body, task).run(result.brain, trace)
    same = q == result.fitness
    print(f"run {log.run}, generation {options.generation}, rank {options.rank}: robot {result.robot} on "
          f"{task.name}; recorded q = {result.fitness!r}, replayed q = {q!r}: "
          f"{'identical' if same else 'DIFFERENT'}")
    if options.render:
        from vsr_sim.render import render
        drawn = render(body, task, trace, options.render)
        print(f"drawn: {drawn['path']} ({drawn['frames']} frames, {drawn['bytes'] // 1024} KiB)")
    return 0 if same else 1


def adapted_qos(offered: list[dict]) -> QoSProfile:
    """QoS that matches every offered profile (qos_dict()s of a bag) and loses nothing they keep:
    reliable and transient-local where all of them are, as rosbag2's adaptive QoS; endpoint
    QoS does not tell the depth, so up to KEPT messages are kept."""
    def every(policy, value):
        return bool(offered) and all(q.get(policy) == value for q in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=KEPT,
                      reliability=ReliabilityPolicy.RELIABLE if every("reliability", "reliable")
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if every("durability", "transient_local")
                      else DurabilityPolicy.VOLATILE)


def play(options) -> int:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException

    from vsr_msgs_py.bag import check, messages
    from vsr_msgs_py.interfaces import message_type

    info = check(options.bag)
    wanted = options.topics or sorted(info.topics)
    unknown = sorted(set(wanted) - set(info.topics))
    if unknown:
        raise ValueError(f"{options.bag} has no topic {', '.join(unknown)}; it has {', '.join(sorted(info.topics))}")
    rclpy.init()
    node = rclpy.create_node("replay")
    publishers = {name: node.create_publisher(message_type(info.topics[name][0]), name, adapted_qos(info.qos[name]))
                  for name in wanted}
    time.sleep(options.delay)                       # as ros2 bag play --delay: subscribers discover us
    count, started, first, previous = 0, time.monotonic(), None, None
    try:
        for topic, _, data, log_time in messages(options.bag, topics=wanted):
            first = log_time if first is None else first
            if previous is not None and log_time - previous > MAX_PAUSE * 1e9:
                first += log_time - previous - int(MAX_PAUSE * 1e9)     # a stopped run's downtime
            previous = log_time
            delay = started + (log_time - first) / 1e9 / options.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            publishers[topic].publish(data)
            count += 1
        for publisher in publishers.values():      # latched messages reach the subscribers before we go
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        print(f"published {count} messages on {len(publishers)} topics in {time.monotonic() - started:.1f} s")
    except (KeyboardInterrupt, ExternalShutdownException):
        print(f"interrupted after {count} messages", file=sys.stderr)
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-replay", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    player = commands.add_parser("play", help="republish the recorded messages")
    player.add_argument("bag", type=Path)
    player.add_argument("--rate", type=float, default=1.0, help="speed factor of the recorded timing (default 1)")
    player.add_argument("--topics", nargs="+", help="only these topics (default: all)")
    player.add_argument("--delay", type=float, default=1.0,
                        help="seconds to wait before the first message, for subscribers to discover the player "
                             "(default 1)")
    robot = commands.add_parser("robot", help="re-simulate one robot and check its q")
    robot.add_argument("bag", type=Path)
    robot.add_argument("--generation", type=int, help="generation, from 0")
    robot.add_argument("--best", action="store_true", help="the robot that reached the run's q*")
    robot.add_argument("--rank", type=int, default=0, help="rank in its generation, 0 = the best (default)")
    robot.add_argument("--render", type=Path, help="draw the episode into this .gif (or .mp4)")
    robot.add_argument("--run", help="the run id, for a bag that holds several runs")
    options = parser.parse_args(argv)
    if options.command == "play" and not options.rate > 0:
        parser.error("--rate must be > 0")
    try:
        return play(options) if options.command == "play" else replay_robot(options)
    except (ValueError, RuntimeError) as error:
        print(f"vsr-replay: {error}", file=sys.stderr)
        return 1
