"""The ``paper`` mapper: the paper's reconstruction, eq. (10), with its view-scope fill.

Modules: ``mapper`` (the method and its state), ``fill`` (filling Γ(k) with the filter's
estimates, with its compiled kernel).
"""

from fieldseek.estimation.paper.mapper import PaperMapper, PaperMapState

__all__ = ["PaperMapState", "PaperMapper"]
