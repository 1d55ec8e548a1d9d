"""The paper's experiments (§4) on Dask: Table 1 (:mod:`.table1`), the
penalty-weight sweep (Fig. 8, :mod:`.penalty_sweep`) and the
mutation-distance sweep (Fig. 9, :mod:`.mutation_sweep`).

Runs are :class:`RunSpec` s executed by :func:`run_specs` on a Dask client
from :func:`connect`; finished runs are rows of a :class:`RunStore`
(``runs.parquet``); :mod:`.report` writes the Markdown reports and figures.
Command line: ``udqd experiment table1|penalty-sweep|mutation-sweep``.
"""

from .runner import close, connect, run_specs
from .runs import RunSpec
from .store import RunStore
from .table1 import PAPER_TABLE1, run_table1, summarize

__all__ = ["PAPER_TABLE1", "RunSpec", "RunStore", "close", "connect", "run_specs", "run_table1", "summarize"]
