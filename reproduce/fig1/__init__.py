"""Fig. 1's wing (appendix D.1): MINE mutual information per Walker2d viewpoint, its teacher, runs and plot."""
