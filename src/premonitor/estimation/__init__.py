"""Grid Bayesian estimation of the unmeasured input (paper Section IV)."""

from premonitor.estimation.base import FilterEvent, FilterUpdate
from premonitor.estimation.grid import FilterConfig, GridBayesFilter, InputGrid

__all__ = ["FilterEvent", "FilterUpdate", "FilterConfig", "GridBayesFilter", "InputGrid"]
