"""Figures drawn from run CSVs only (no torch, no dm_control)."""
