"""posefix on Ray: one task per log over a cluster, retried when a worker dies, one report.

``run_batch`` (driver) fans logs out; ``process_log`` (task) runs the posefix binary on one
log and commits its output and summary; ``layout`` says where results live and when they are
complete. The command line is ``posefix-ray`` (``python -m posefix_ray``).
"""

from .driver import UsageError, find_inputs, run_batch
from .layout import LogPaths, why_incomplete
from .task import process_log

__all__ = ["LogPaths", "UsageError", "find_inputs", "process_log", "run_batch", "why_incomplete"]
__version__ = "0.1.0"
