"""Post-processing for validation reports: tables and checks (``report``) and PNG plots (``plots``).

matplotlib is imported only inside the plotting functions (Agg backend).
"""

from .plots import convergence_plot, deformed_shape_plot, error_time_plot, profile_plot, trajectory_plot
from .report import (Check, Column, checks_table, format_value, is_monotone, markdown_table, nearest_row,
                     observed_order, write_csv, write_table)

__all__ = [
    "Check", "Column", "checks_table", "format_value", "is_monotone", "markdown_table", "nearest_row",
    "observed_order", "write_csv", "write_table",
    "convergence_plot", "deformed_shape_plot", "error_time_plot", "profile_plot", "trajectory_plot",
]
