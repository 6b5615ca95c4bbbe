"""The launch file's arguments as the vsr-launch command line it runs (launch itself is
not on PyPI: the conversion is all the file does besides starting vsr-launch)."""
import pytest

from vsr_evolution.core.options import parse_run_args, run_parser
from vsr_evolution.core.run import RunConfig
from vsr_evolution.deploy.launch_arguments import ARGUMENTS, vsr_launch_command
from vsr_evolution.deploy.pool import add_pool_arguments, pool_settings

DEFAULTS = {name: default for name, (default, _) in ARGUMENTS.items()}


def parsed(command: list[str]):
    """The settings vsr-launch takes from `command` (its parser, without starting anything)."""
    parser = run_parser("vsr-launch", "")
    add_pool_arguments(parser, "OUT")
    parser.add_argument("--resume")
    parser.add_argument("--no-record", action="store_true")
    options, config = parse_run_args(parser, command)
    return options, config, pool_settings(options)


def test_the_defaults_are_a_default_run():
    command = vsr_launch_command(DEFAULTS)           # bodies:='' once arrived as None and failed
    assert command == ["--out", "runs/launch"]
    options, config, settings = parsed(command)
    assert config == RunConfig() and str(options.out) == "runs/launch" and not options.no_record
    assert (settings.learners, settings.discovery) == (1, None)


def test_every_argument_has_a_description():
    assert all(description for _, description in ARGUMENTS.values())


def test_given_arguments_become_options():
    bodies = "00000/33333/30003/30003/40004 00000/44444/40004/40004/30003"
    command = vsr_launch_command(DEFAULTS | {"task": "carry", "learners": "2", "workers": "4", "bodies": bodies,
                                             "pop": "2", "gens": "1", "strategy": "individual",
                                             "catch_per_episode": "True", "record": "false",
                                             "discovery_server": "own", "out": "2026"})
    options, config, settings = parsed(command)
    assert config == RunConfig(task="carry", strategy="individual", bodies=bodies, pop=2, gens=1,
                               catch_per_episode=True)
    assert str(options.out) == "2026" and options.no_record       # a folder named like a number stays a name
    assert (settings.learners, settings.workers, settings.server()) == (2, 4, ("127.0.0.1:11811", True))


def test_a_resumed_run_takes_no_out():
    assert vsr_launch_command(DEFAULTS | {"resume": "runs/x"}) == ["--resume", "runs/x"]


@pytest.mark.parametrize("values,problem", [
    ({"popp": "3"}, "unknown launch argument 'popp'"),
    ({"record": "maybe"}, "record:= is true or false, got 'maybe'"),
])
def test_bad_arguments_are_named(values, problem):
    with pytest.raises(ValueError, match=problem):
        vsr_launch_command(DEFAULTS | values)
