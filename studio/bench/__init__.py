"""``studio bench``: our code against the peers named in the issues, side by side, in one run.

Each area has one module here with ``run(*, quick: bool = False) -> list[BenchRow]``; optional
peers (scikit-learn, gmr, movement_primitives, daqp) are imported inside it and reported as
"not installed" when missing. Speed is measured here, never asserted in tests.
"""

from studio.bench.table import BenchRow, format_table, time_call

__all__ = ["BenchRow", "format_table", "time_call"]
