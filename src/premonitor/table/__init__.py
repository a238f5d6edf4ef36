"""Precomputed reach tables (paper Section V, "precomputed reachability bounds").

A table holds, for every speed cell and every input grid point, the body-frame
reach sets of steps ``1..N`` computed by :mod:`premonitor.reachability`.  The
models are invariant to translation and rotation, so at run time a measured
state selects a speed cell, obstacles are moved into its body frame and the
stored sets are tested against them.
"""

from premonitor.table.spec import PRESETS, TableSpec, preset
from premonitor.table.store import FORMAT_VERSION, ReachTable, load_table, save_table
from premonitor.table.build import precompute
from premonitor.table.predictor import TablePredictor, load_table_predictor

__all__ = ["PRESETS", "TableSpec", "preset", "FORMAT_VERSION", "ReachTable", "load_table", "save_table",
           "precompute", "TablePredictor", "load_table_predictor"]
