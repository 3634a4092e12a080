"""Results: run CSVs gathered into tidy results/<experiment>.csv files, read back with checks."""
