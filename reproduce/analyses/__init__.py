"""Analyses of finished runs: the claims table, viewmaps (intrinsic rewards over camera poses), the sensory replay."""
