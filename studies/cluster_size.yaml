name: cluster_size
description: >
  A chain of cells (omega = 4, v = 0.9) pulled apart at its end cells, swept over the number of cells: the pull-off
  force and the rest length against the chain's length (one row per chain, on local processes or a Dask cluster).
protocol: ../protocols/cluster_pull.yaml
vary:
  cluster.cells: [2, 3, 4, 5, 6]
