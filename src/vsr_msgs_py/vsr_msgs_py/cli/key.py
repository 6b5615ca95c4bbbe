"""vsr-key: the deployment key that the nodes of a run sign their traffic with.

  new FILE     a new random key in FILE (only its owner may read it; an existing file
               is never overwritten). Copy it to every host of the run and give it to
               each node (--key FILE, or VSR_KEY=FILE), as with SLURM's munge key.
  check FILE   exit 1 unless FILE holds a key
"""
import argparse
import sys

from vsr_msgs_py.signing import Key, new_key


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-key", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    for command, text in [("new", "make a new key file"), ("check", "check a key file")]:
        commands.add_parser(command, help=text).add_argument("file", metavar="FILE")
    options = parser.parse_args(argv)
    try:
        if options.command == "new":
            print(f"a new deployment key in {new_key(options.file)}")
        else:
            Key.load(options.file)
            print(f"{options.file}: a deployment key")
    except FileExistsError:
        print(f"vsr-key: {options.file} exists; a key is never overwritten", file=sys.stderr)
        return 1
    except (OSError, ValueError) as error:
        print(f"vsr-key: {error}", file=sys.stderr)
        return 1
    return 0
