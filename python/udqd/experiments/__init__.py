"""The paper's experiments (§4) on Dask, and the questions its conclusion
leaves open.

Each experiment is a module that owns its runs, summary and report, listed
once in :mod:`.registry`: Table 1 (:mod:`.table1`), the penalty-weight
sweep (Fig. 8, :mod:`.penalty_sweep`), the mutation-distance sweep (Fig. 9,
:mod:`.mutation_sweep`), the behaviour model and the weight-free rules
(:mod:`.behaviour`), chains of decisions (:mod:`.decisions`), taking a
decision back (:mod:`.retraction`), a user who errs (:mod:`.noisy_user`)
and Pareto cells (:mod:`.pareto`).

Runs are :class:`RunSpec` s (one row each) or :class:`Job` s (one row per
step) executed by :func:`run` on a Dask client from :func:`connect`;
finished runs are rows of a :class:`RunStore` (``runs.parquet``), skipped
when run again. Command line: ``udqd experiment NAME``.
"""

from .jobs import Job
from .runner import close, connect, run, run_jobs, run_specs
from .runs import RunSpec
from .store import RunStore
from .table1 import PAPER_TABLE1, run_table1, summarize

__all__ = ["PAPER_TABLE1", "Job", "RunSpec", "RunStore", "close", "connect", "run", "run_jobs", "run_specs",
           "run_table1", "summarize"]
