"""Eligibility traces: how a visit marks e(s, a), shared by the learners that keep traces."""

from __future__ import annotations

from wallfollow.config import TRACE_KINDS


def check_trace_kind(trace: str) -> None:
    """Refuse a trace kind other than ``TRACE_KINDS`` (config validation names the key for users)."""
    if trace not in TRACE_KINDS:
        raise ValueError(f"trace must be one of {', '.join(TRACE_KINDS)}, got {trace!r}")


def trace_code(trace: str) -> int:
    """The compiled kernels' code of a trace kind: how a visit marks e(s, a), after the decay
    e <- gamma * lambda * e:

    replacing     e(s, a) = 1
    accumulating  e(s, a) = e(s, a) + 1
    dutch         e(s, a) = (1 - alpha) e(s, a) + 1  (van Seijen et al. 2016, tabular)
    """
    check_trace_kind(trace)
    return TRACE_KINDS.index(trace)
