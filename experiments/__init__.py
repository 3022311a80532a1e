"""The paper's experiments beyond one run: study designs and the studies queued from them,
the post-hoc learning plan (the paper's Table 1), the learning-budget study and the recheck
of a run's best robots. Shared by the command line, the API and the analysis, so none of
them imports another for it."""
