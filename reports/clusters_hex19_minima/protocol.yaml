name: clusters_hex19_minima
description: 'A centre cell and two hexagonal rings (19 cells) at omega = 4, v lowered
  from 0.99 to 0.96.  At each v the stable states reached by kicks along the four
  softest modes are listed, with the copies the stack''s symmetry maps onto each other,
  and each is joined to its nearest other state of the same contact graph by a minimum-energy
  path (the barrier: its saddle, index 1, verified).  The paper reports "many different
  shapes which have very similar total energy" below v = 0.98 (Sec. IV.B).

  '
protocol: cluster_scan
cluster:
  shape: hexagonal
  rings: 2
omega: 4.0
reduced_volume:
- 0.99
- 0.975
- 0.96
back: false
nodes_per_piece: 9
equilibria: 4
barriers: true
output:
  figures: true
  report: true
