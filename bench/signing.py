"""What signing costs: the CPU time an episode's messages spend on HMAC signatures (the
learner signs the request and checks the answer, the worker checks the request and
signs the answer, and a result of `evals` samples is signed once, checked by the
manager, archive and recorder), against their serialization alone (what DDS does with
or without a key) and against the episode itself. Interleaved in one process: for each
round, serialization, signing and an episode, medians of thread CPU time.
Prints `signing_over_serialization: X` and, last, `signing_over_episode: Y`.
"""
import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from vsr_msgs.msg import LearningResult
from vsr_msgs.srv import EvaluateEpisode
from vsr_msgs_py.convert import body_to_msg, samples_to_msgs, task_to_msg
from vsr_msgs_py.signing import Key, new_key
from vsr_sim import body as vbody
from vsr_sim.episode import run_episode
from vsr_sim.tasks import make_task

BODY = vbody.parse("00000/33333/30003/30003/40004")


def cpu(work, repeat: int) -> float:
    """Thread CPU seconds of one call of `work`, the mean of `repeat` calls."""
    start = time.thread_time()
    for _ in range(repeat):
        work()
    return (time.thread_time() - start) / repeat


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--evals", type=int, default=100, help="samples of a result (the paper's n_final)")
    options = parser.parse_args()
    key = Key.load(new_key(Path(tempfile.mkdtemp()) / "key"))
    rng = np.random.default_rng(0)
    task = make_task("simple")
    x = rng.random(task.parameter_count)
    request = EvaluateEpisode.Request(body=body_to_msg(BODY), task=task_to_msg(task), parameters=x)
    response = EvaluateEpisode.Response(success=True, q=1.5)
    result = LearningResult(run="r" * 32, generation=3, robot=7,
                            samples=samples_to_msgs(rng.random((options.evals, len(x))), rng.random(options.evals)))

    def sign():                          # signed once and checked once, a result checked 3 times
        key.verify(key.sign(request)), key.verify(key.sign(response))

    def sign_result():
        key.sign(result)
        for _ in range(3):
            key.verify(result)

    serial, signing, episodes = [], [], []
    for _ in range(options.rounds):
        serial.append(cpu(lambda: (serialize_message(request), serialize_message(response)), 200)
                      + cpu(lambda: serialize_message(result), 10) / options.evals)
        signing.append(cpu(sign, 200) + cpu(sign_result, 10) / options.evals)
        episodes.append(cpu(lambda: run_episode(BODY, x, task), 1))
    serial, signing, episode = (statistics.median(v) for v in (serial, signing, episodes))
    print(f"per episode: serialization {serial * 1e6:.0f} us, signing and checking {signing * 1e6:.0f} us, "
          f"the episode {episode * 1e3:.0f} ms (medians of {options.rounds} rounds, thread CPU time)")
    print(f"signing_over_serialization: {signing / serial:.2f}")
    print(f"signing_over_episode: {signing / episode:.5f}")


if __name__ == "__main__":
    main()
