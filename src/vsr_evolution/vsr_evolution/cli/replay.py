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
from pathlib import Path

from rclpy.executors import ExternalShutdownException

from vsr_evolution.analysis.replay import replayed_robot
from vsr_msgs_py.bag.play import play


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
        if options.command == "play":
            try:
                count, topics = play(options.bag, options.topics, options.rate, options.delay)
            except (KeyboardInterrupt, ExternalShutdownException):
                print("interrupted", file=sys.stderr)
                return 130
            print(f"published {count} messages on {topics} topics")
            return 0
        replayed = replayed_robot(options.bag, options.run, options.generation, options.rank, options.best,
                                  options.render)
    except (ValueError, RuntimeError) as error:         # a robot or bag not there, or a simulator that differs
        print(f"vsr-replay: {error}", file=sys.stderr)
        return 2 if isinstance(error, ValueError) else 1
    same = replayed.q == replayed.recorded_q
    print(f"run {replayed.run}, generation {replayed.generation}, rank {replayed.rank}: robot {replayed.robot} on "
          f"{replayed.task}; recorded q = {replayed.recorded_q!r}, replayed q = {replayed.q!r}: "
          f"{'identical' if same else 'DIFFERENT'}")
    if replayed.drawn:
        drawn = replayed.drawn
        print(f"drawn: {drawn['path']} ({drawn['frames']} frames, {drawn['bytes'] // 1024} KiB)")
    return 0 if same else 1
