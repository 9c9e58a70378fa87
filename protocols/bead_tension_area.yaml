# Uniaxial pull of a bead chain whose cells keep their area (seed paper Sec. IV.C, Figs. 12-13).
name: bead_tension_area
description: >
  The periodic bead chain with the cell area fixed at reduced volume v = 0.9, pulled from the
  feasibility edge (the stadium spacing R_s = 2 - 2 sqrt(1 - v), paper Eq. 44) to pull-off. One cell
  per period, full cell (no symmetry assumed), so the stability column shows where the symmetric
  state stops being a minimum.
protocol: uniaxial_pull
lattice: chain
omega: [4, 8]
reduced_volume: 0.9
load:
  measure: spacing
  start: 1.3680
  stop: failure
  points: 50
solver: auto
output:
  shapes: 4
