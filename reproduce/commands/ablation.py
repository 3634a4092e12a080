"""`reproduce ablation --remove amim`: MOSER's default runs and the runs without one part, on the
DMC tasks (Fig. 5a's cell restricted to that variant; appendix Table 2).

The removed part's override comes from reproduce.registry.ABLATIONS; its runs live in
runs/moser/<task>/<profile>/-<part>/seed<k> beside the default ones, and the sweep options of
`reproduce <experiment>` apply (--profile, --seeds, --tasks, --workers, --backend, --dry-run).
When it ends, results/table2.csv is rewritten from every finished ablation run.
"""
from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    """`reproduce ablation --remove vwm|amim|nfp|frm [sweep options]`."""
    from reproduce.commands.experiment import ablation_main

    return ablation_main(argv)
