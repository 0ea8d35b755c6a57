"""Eligibility traces: how a visit marks e(s, a), for the learners that keep traces.

Every kind marks e(s, a), after the decay e <- gamma * lambda * e, as ``e(s, a) <- keep * e(s, a) + 1``;
the kinds differ only in how much of the decayed trace they keep, so the compiled updates take that share
and know no names:

replacing     keep 0          e(s, a) = 1
accumulating  keep 1          e(s, a) = e(s, a) + 1
dutch         keep 1 - alpha  e(s, a) = (1 - alpha) e(s, a) + 1  (van Seijen et al. 2016, tabular)
"""

from __future__ import annotations

from wallfollow.config import TRACE_KINDS


def check_trace_kind(trace: str) -> None:
    """Refuse a trace kind other than ``TRACE_KINDS`` (config validation names the key for users)."""
    if trace not in TRACE_KINDS:
        raise ValueError(f"trace must be one of {', '.join(TRACE_KINDS)}, got {trace!r}")


def trace_keep(trace: str, alpha: float) -> float:
    """The share of the decayed e(s, a) a visit keeps before adding 1 (table above)."""
    check_trace_kind(trace)
    keep = {"replacing": 0.0, "accumulating": 1.0, "dutch": 1.0 - alpha}
    return keep[trace]
