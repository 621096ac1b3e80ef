"""Thresholds of the evaluation protocol (``../shared/evaluation-protocol.md``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class EvaluationConfig:
    """How tracked joints are scored against ground truth."""

    grace_s: float = 0.5  #: first seconds not scored (the tracker initialises there)
    lost_m: float = 0.20  #: a joint further than this from its truth is lost in that frame
    recover_s: float = 2.0  #: an episode of loss longer than this makes the sequence class 0
    pck_m: float = 0.10  #: threshold of PCK (fraction of joint errors at most this)
