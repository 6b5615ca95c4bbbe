"""Conversions between vsr_msgs messages and the science core's plain numpy types.

Every conversion from a message validates what it can see without the core (lengths,
ranges, finite values) and raises ValueError naming the field, so a node can answer a
bad request with a failed response and keep serving.
"""
