"""A run's settings by name, as the manager's ROS parameters and their parameters file
give them; vsr-launch and vsr-evolve read that file by the same rule as the manager."""
import dataclasses
import re
from pathlib import Path

import yaml

from vsr_evolution.core.run import RunConfig

# The manager's parameters besides RunConfig's fields, with their defaults.
# verify: the fraction of results whose best sample is evaluated again (its cost is one
# episode per verified result: 1000 * verify / evals episodes per 1000).
EXTRA = {"out": "runs/manager", "run_id": "", "resume": "", "verify": 0.1}
DEFAULTS = {f.name: f.default for f in dataclasses.fields(RunConfig)} | EXTRA


class _Loader(yaml.SafeLoader):
    """YAML as ROS reads a parameters file: `1e-3` is a float (YAML 1.1 wants `1.0e-3`)."""


_Loader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
                              list("-+.0123456789"))


def ros_yaml(text: str):
    """A YAML document (or one value) as ROS reads it."""
    return yaml.load(text, Loader=_Loader)


def typed(name: str, value):
    """`value` as parameter `name` takes it; ValueError if the name is unknown or the value
    of another type. An int is taken where a float is due (il_sigma: 0)."""
    if name not in DEFAULTS:
        raise ValueError(f"unknown parameter {name!r}; the manager's are {', '.join(DEFAULTS)}")
    default = DEFAULTS[name]
    if isinstance(default, float) and type(value) is int:
        value = float(value)
    if type(value) is not type(default):
        raise ValueError(f"parameter {name} must be of type {type(default).__name__}, got {value!r}")
    return value


def settings(given: dict) -> dict:
    """Every parameter, from the ones `given` and the defaults; ValueError naming an
    unknown parameter, a value of the wrong type, or a setting RunConfig refuses."""
    values = DEFAULTS | {name: typed(name, value) for name, value in given.items()}
    config_of(values)
    if not 0.0 <= values["verify"] <= 1.0:
        raise ValueError(f"verify is the fraction of results evaluated again, in [0, 1]; got {values['verify']}")
    return values


def config_of(values: dict) -> RunConfig:
    """The RunConfig of the values named like its fields (the others are not its)."""
    return RunConfig(**{f.name: values[f.name] for f in dataclasses.fields(RunConfig)})


def read_params_file(path: Path) -> dict:
    """The manager's parameters in a ROS 2 parameters file (`manager:` or `/**:`, then
    `ros__parameters:`), each checked by `typed`; ValueError naming what is wrong."""
    try:
        document = ros_yaml(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ValueError(f"cannot read the params file {path}: {error}") from None
    nodes = [value for key, value in document.items() if key in ("manager", "/manager", "/**")] \
        if isinstance(document, dict) else []
    if len(nodes) != 1 or not isinstance(nodes[0], dict) or not isinstance(nodes[0].get("ros__parameters"), dict):
        raise ValueError(f"{path} is not a parameters file of the manager: expected 'manager: ros__parameters: "
                         f"{{...}}' (or '/**:')")
    try:
        return {name: typed(name, value) for name, value in nodes[0]["ros__parameters"].items()}
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
