"""Analysis of played episodes: DTW alignment and clustering of trajectories, per-condition
statistics, the paper's figures 5-10 and the self-contained HTML report.

Submodules: ``dtw``, ``cluster``, ``stats``, ``table``, ``findings``, ``figures``, ``report``,
``pipeline`` (store -> report). Import from them; nothing heavy is imported here so that
``taskgames --help`` stays fast.
"""
