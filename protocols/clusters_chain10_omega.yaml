# The 10-cell chain at v = 0.94 for omega = 4 ... 9 (seed paper Fig. 8).
name: clusters_chain10_omega
description: >
  Ten cells in a row at reduced volume 0.94, one scan per adhesion potential omega = 4, 5, 6, 7, 8, 9
  (each from its own start).  The paper reports waves whose amplitude and period fall as omega rises (Fig. 8).
protocol: cluster_scan
cluster: {shape: chain, cells: 10}
omega: [4, 5, 6, 7, 8, 9]
reduced_volume: [0.9, 0.92, 0.94]
nodes_per_piece: 13
equilibria: 4
