"""vsr-discovery: a Fast DDS discovery server, for networks without multicast (clusters,
clouds). It runs the wheels' `fast-discovery-server` with the shared libraries it needs
(which it does not find as installed). Every node of the system then takes
ROS_DISCOVERY_SERVER=HOST:PORT (`vsr-launch --discovery-server HOST:PORT` sets it for its
own nodes, or starts a server of its own without HOST:PORT).
"""
import argparse
import os
import site
import sys

from vsr_msgs_py.spin import end_with_parent

SERVER = "fast-discovery-server"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="vsr-discovery", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--port", type=int, default=11811, help="UDP port it listens on (default 11811)")
    parser.add_argument("--address", default="0.0.0.0", help="address it listens on (default: all)")
    parser.add_argument("--id", type=int, default=0,
                        help="its place in ROS_DISCOVERY_SERVER when there are several (default 0)")
    options = parser.parse_args(argv)
    binary = os.path.join(sys.prefix, "bin", SERVER)
    if not os.access(binary, os.X_OK):
        print(f"vsr-discovery: {binary} is missing: set up the venv with make setup", file=sys.stderr)
        return 1
    libraries = [os.path.join(sys.prefix, "lib")] + [os.path.join(p, "ros_fastrtps.libs")
                                                     for p in site.getsitepackages()]
    env = os.environ | {"LD_LIBRARY_PATH": os.pathsep.join(
        libraries + [p for p in os.environ.get("LD_LIBRARY_PATH", "").split(os.pathsep) if p])}
    end_with_parent()                          # kept across exec: it ends with a vsr-launch that started it
    os.execve(binary, [binary, "--server-id", str(options.id), "--udp-address", options.address,
                       "--udp-port", str(options.port)], env)
