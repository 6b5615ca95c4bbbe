"""Node names that stay distinct on any number of hosts: servers of one service name
would all receive every request, so each learner and worker needs its own name."""
import uuid


def unique_name(kind: str) -> str:
    return f"{kind}_{uuid.uuid4().hex[:8]}"
