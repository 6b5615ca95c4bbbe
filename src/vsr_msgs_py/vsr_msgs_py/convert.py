"""Message <-> numpy conversions, with the checks a message allows.

vsr_msgs_py imports no core package (the core's nodes import it, and package
dependencies must not form a cycle): core objects go in by their attributes, and come
out as numpy arrays or as keyword arguments of the core's constructors. Every
conversion from a message raises ValueError naming the field that is wrong.
"""
import numpy as np

from vsr_msgs.msg import (
    Body,
    GenerationStats,
    LearningJob as LearningJobMsg,
    LearningResult,
    Run,
    RunExtras,
    RunRules,
    Sample,
    Task,
    UnstableEpisodes,
)
from vsr_msgs.srv import EvaluateEpisode

BODY_SIDE = 5


def body_to_msg(body) -> Body:
    """A 5 x 5 body array as a Body message (row-major)."""
    array = np.asarray(body)
    if array.shape != (BODY_SIDE, BODY_SIDE):
        raise ValueError(f"body must be {BODY_SIDE} x {BODY_SIDE}, got shape {array.shape}")
    if array.min() < 0 or array.max() > 4:
        raise ValueError("body values must be in 0..4")
    return Body(voxels=array.astype(np.uint8).ravel())


def body_from_msg(msg: Body) -> np.ndarray:
    """The body of a Body message as a 5 x 5 int array; ValueError for symbols above 4."""
    array = np.asarray(msg.voxels, dtype=np.int64).reshape(BODY_SIDE, BODY_SIDE)
    if array.max() > 4:
        raise ValueError(f"body.voxels holds symbol {array.max()}; voxel types are 0..4")
    return array


def parameters_from_msg(values, field: str = "parameters") -> np.ndarray:
    """A parameter vector of a message, finite and in the box [0, 1]."""
    x = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{field} hold NaN or infinite values")
    if x.size and (x.min() < 0.0 or x.max() > 1.0):
        raise ValueError(f"{field} must lie in the box [0, 1]")
    return x


def ping_request() -> EvaluateEpisode.Request:
    """An episode request that asks only for an answer (no parameters), so that a new
    client knows the worker's answers reach it."""
    return EvaluateEpisode.Request()


def is_ping(request: EvaluateEpisode.Request) -> bool:
    return not len(request.parameters)


def task_to_msg(task) -> Task:
    """A core Task (name, distance_inputs, catch_offset and the episode's rules) as a message."""
    ox, oy = task.catch_offset
    return Task(name=task.name, distance_inputs=task.distance_inputs, catch_offset_x=ox, catch_offset_y=oy,
                on_instability=task.on_instability, voxel_area=task.voxel_area)


def task_fields(msg: Task) -> dict:
    """Keyword arguments of the core's Task (which checks the name, offsets and rules)."""
    return {"name": msg.name, "distance_inputs": bool(msg.distance_inputs),
            "catch_offset": (int(msg.catch_offset_x), int(msg.catch_offset_y)),
            "on_instability": msg.on_instability, "voxel_area": msg.voxel_area}


def samples_to_msgs(X, q) -> list[Sample]:
    return [Sample(parameters=np.asarray(x, dtype=float), q=float(value)) for x, value in zip(X, q)]


def samples_from_msgs(samples: list[Sample]) -> tuple[np.ndarray, np.ndarray]:
    """(X, q) of Sample messages: all vectors of one length, in the box, q finite."""
    if not samples:
        return np.zeros((0, 0)), np.zeros(0)
    lengths = {len(s.parameters) for s in samples}
    if len(lengths) != 1:
        raise ValueError(f"samples have parameter vectors of different lengths {sorted(lengths)}")
    X = np.array([parameters_from_msg(s.parameters, "sample parameters") for s in samples])
    q = np.array([s.q for s in samples], dtype=float)
    if not np.all(np.isfinite(q)):
        raise ValueError("sample q values hold NaN or infinite values")
    return X, q


def result_to_msg(result, run: str, teachers=()) -> LearningResult:
    """A core LearningResult (generation, robot, X, q) of `run` and its teachers as a message."""
    return LearningResult(run=run, generation=result.generation, robot=result.robot,
                          teachers=[int(t) for t in teachers], samples=samples_to_msgs(result.X, result.q))


def result_fields(msg: LearningResult, evals: int | None = None, dimension: int | None = None) -> dict:
    """Keyword arguments of the core's LearningResult; ValueError if it has no samples,
    or other than `evals` samples of `dimension` parameters when they are given."""
    X, q = samples_from_msgs(msg.samples)
    name = f"result of robot {msg.robot} in generation {msg.generation}"
    if not len(q):
        raise ValueError(f"{name} has no samples")
    if evals is not None and len(q) != evals:
        raise ValueError(f"{name} has {len(q)} samples; the run evaluates {evals} per body")
    if dimension is not None and X.shape[1] != dimension:
        raise ValueError(f"{name} has parameter vectors of length {X.shape[1]}; the run's brains have {dimension}")
    return {"generation": int(msg.generation), "robot": int(msg.robot), "X": X, "q": q}


def unstable_to_msg(result, run: str) -> UnstableEpisodes:
    """Which samples of a core LearningResult reported instability, as a message."""
    return UnstableEpisodes(run=run, generation=result.generation, robot=result.robot,
                            samples=[int(i) for i in result.unstable])


def unstable_of(msg: UnstableEpisodes, evals: int) -> tuple:
    """The sample indices of an UnstableEpisodes message; ValueError if one is not below `evals`."""
    samples = tuple(int(i) for i in msg.samples)
    if any(i >= evals for i in samples):
        raise ValueError(f"unstable episodes {list(samples)} of robot {msg.robot} of generation {msg.generation} "
                         f"are not all below its {evals} samples")
    return samples


def job_to_msg(job, run: str) -> LearningJobMsg:
    """A core LearningJob as a message; social learners fetch their L_0 from the archive,
    so only individual learning's theta travels with the job."""
    theta = job.initial[0] if job.strategy == "individual" and job.initial else []
    return LearningJobMsg(run=run, generation=job.generation, robot=job.robot, body=body_to_msg(job.body),
                          task=task_to_msg(job.task), strategy=job.strategy,
                          parent=-1 if job.parent is None else job.parent,
                          theta=np.asarray(theta, dtype=float), seed=job.seed,
                          n_final=job.settings.n_final, n_0=job.settings.n_0,
                          catch_per_episode=job.catch_per_episode, teacher_samples=job.teacher_samples,
                          similar_ties=job.similar_ties)


def job_fields(msg: LearningJobMsg) -> dict:
    """Keyword arguments of the core's LearningJob, but for `task` (task_fields) and
    `settings` (n_final, n_0), which the caller builds with the core's checks."""
    theta = parameters_from_msg(msg.theta, "theta")
    return {"generation": int(msg.generation), "robot": int(msg.robot), "body": body_from_msg(msg.body),
            "initial": (theta,) if len(theta) else (), "use_bo": msg.strategy != "no-bo",
            "seed": int(msg.seed), "catch_per_episode": bool(msg.catch_per_episode),
            "strategy": msg.strategy, "parent": None if msg.parent < 0 else int(msg.parent),
            "teacher_samples": int(msg.teacher_samples), "similar_ties": msg.similar_ties}


ENVELOPE = ("run", "signature")     # the fields of a run message that no core object has


def _with_run(kind, run: str, core):
    """A message of `kind` that repeats a core object's fields, after the run id."""
    return kind(run=run, **{name: getattr(core, name) for name in kind.get_fields_and_field_types()
                            if name not in ENVELOPE})


def run_fields(msg) -> dict:
    """A Run's, RunExtras', RunRules' or GenerationStats' fields but the run id and signature: keyword arguments
    of the core's RunConfig (which checks them) or GenerationStats."""
    return {name: getattr(msg, name) for name in msg.get_fields_and_field_types() if name not in ENVELOPE}


def run_to_msg(run: str, config) -> Run:
    """A run's id and its RunConfig as a message."""
    return _with_run(Run, run, config)


def extras_to_msg(run: str, config) -> RunExtras:
    """The settings of a run's RunConfig that Run does not hold, as a message."""
    return _with_run(RunExtras, run, config)


def rules_to_msg(run: str, config) -> RunRules:
    """The rules of a run's RunConfig (its profile and the episode's and Similar-*'s rules) as a message."""
    return _with_run(RunRules, run, config)


def stats_to_msg(run: str, stats) -> GenerationStats:
    """A finished generation's figures (the core's GenerationStats) as a message."""
    return _with_run(GenerationStats, run, stats)

