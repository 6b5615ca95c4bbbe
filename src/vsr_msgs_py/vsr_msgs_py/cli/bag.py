"""vsr-bag: check, recover or describe the bags of runs (rosbag2 bags: metadata.yaml + MCAP).

  check BAG...    exit 1 unless every bag reads whole
  recover BAG...  complete the bag of a killed run: everything flushed is kept
  info BAG        topics, types, message counts, duration and files
"""
import argparse
import sys

from vsr_msgs_py.bag import check, recover


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-bag", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    for command, nargs, text in [("check", "+", "exit 1 unless every bag reads"),
                                 ("recover", "+", "complete the bags of killed runs"),
                                 ("info", 1, "topics, types, counts, duration and files")]:
        commands.add_parser(command, help=text).add_argument("bags", nargs=nargs, metavar="BAG")
    options, status = parser.parse_args(argv), 0
    for bag in options.bags:
        try:
            info = recover(bag) if options.command == "recover" else check(bag)
        except (ValueError, OSError) as error:
            print(f"vsr-bag: {error}", file=sys.stderr)
            status = 1
            continue
        files = [f"  {path.name}: {count} messages" + " (repaired)" * (path in info.repaired)
                 for path, count in info.files.items()]
        if options.command == "info":
            print(f"{bag}: {info.message_count} messages, {info.duration_ns / 1e9:.3f} s",
                  *(f"  {name}  {kind}  {count}" for name, (kind, count) in info.topics.items()), "files:", *files,
                  sep="\n")
        elif options.command == "check":
            print(f"{bag}: ok, {info.message_count} messages on {len(info.topics)} topics in {len(files)} file(s)")
        else:
            what = f"recovered {len(info.repaired)} file(s)" if info.repaired else "was complete"
            print(f"{bag}: {what}; {info.message_count} messages saved", *files, sep="\n")
    return status
