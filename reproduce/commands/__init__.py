"""The commands of `reproduce`: argparse and printing, one file each, calling library functions."""
