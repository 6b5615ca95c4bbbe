"""The arguments of `ros2 launch vsr_evolution evolution.launch.py` and the vsr-launch
command line they stand for: the launch file runs vsr-launch, so a run started with
`ros2 launch` has the same nodes, restarts, resume and bag checks as one started with
vsr-launch. Pure: launch and launch_ros (not on PyPI) are needed only by the file."""
import dataclasses
import os

from vsr_evolution.core.options import HELP
from vsr_evolution.core.run import RunConfig
from vsr_evolution.core.settings import EXTRA

# name -> (default as the launch file shows it, description); "" leaves vsr-launch's default.
ARGUMENTS = {f.name: (str(f.default).lower() if isinstance(f.default, bool) else str(f.default), HELP[f.name])
             for f in dataclasses.fields(RunConfig)} | {
    "out": ("runs/launch", "the run's folder: its files, nodes.log and bag (new, unless resume:=)"),
    "overwrite": ("false", "write into an out that is not empty, replacing the run files in it"),
    "resume": ("", "a run's folder to go on with from its bag (then give no run settings)"),
    "learners": ("1", "learner processes"),
    "workers": (str(os.cpu_count()), "simulation-worker processes"),
    "slots": ("0", "bodies each learner learns at once (0: its share of a generation)"),
    "verify": (str(EXTRA["verify"]), "the fraction of results a worker evaluates again before they are accepted"),
    "key": ("", "the deployment key file (default: $VSR_KEY, else out/key, made for the run)"),
    "discovery_server": ("", "HOST:PORT of a Fast DDS discovery server, or 'own' for one of the run's own "
                             "(default: multicast discovery)"),
    "record": ("true", "record the run into out/bag"),
}
FLAGS = {f.name for f in dataclasses.fields(RunConfig) if isinstance(f.default, bool)} | {"record", "overwrite"}


def _flag(name: str, text: str) -> bool:
    if text.lower() not in ("true", "false"):
        raise ValueError(f"{name}:= is true or false, got {text!r}")
    return text.lower() == "true"


def vsr_launch_command(values: dict[str, str]) -> list[str]:
    """The vsr-launch arguments of the launch arguments `values` (text, as launch gives
    them); ValueError naming an unknown argument or a flag that is neither true nor
    false. vsr-launch checks every other value, before anything starts."""
    unknown = sorted(set(values) - set(ARGUMENTS))
    if unknown:
        raise ValueError(f"unknown launch argument {unknown[0]!r}; the arguments are {', '.join(ARGUMENTS)}")
    values = {name: text for name, text in values.items() if text != ARGUMENTS[name][0]}
    if values.get("resume"):
        values.pop("out", None)
    command = []
    for name, text in values.items():
        option = "--" + name.replace("_", "-")
        if name == "record":
            command += [] if _flag(name, text) else ["--no-record"]
        elif name in FLAGS:
            command += [option] if _flag(name, text) else []
        elif name == "discovery_server":
            command += [option] + ([] if text == "own" else [text])
        else:
            command += [option, text]
    if "resume" not in values and "out" not in values:
        command += ["--out", ARGUMENTS["out"][0]]
    return command
