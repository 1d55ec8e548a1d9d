"""The paper's experiments (§4): Table 1 of user selection drift."""

from .table1 import run_table1, summarize

__all__ = ["run_table1", "summarize"]
