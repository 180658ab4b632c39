"""Disturbances acting on the hulls: the paper's analytic ones, current, wind and waves."""
