"""Analysis of recorded responses: pure numpy in, typed results out."""

from lab.analysis.chattering import chattering
from lab.analysis.step_metrics import StepMetrics, step_metrics

__all__ = ["StepMetrics", "chattering", "step_metrics"]
