name: bead_tension_area
description: 'The periodic bead chain with the cell area fixed at reduced volume v
  = 0.9, pulled from the feasibility edge (the stadium spacing R_s = 2 - 2 sqrt(1
  - v), paper Eq. 44) to pull-off. One cell per period, full cell (no symmetry assumed),
  so the stability column shows where the symmetric state stops being a minimum.

  '
protocol: uniaxial_pull
lattice: chain
omega:
- 4.0
- 8.0
reduced_volume: 0.9
load:
  measure: spacing
  start: 1.368
  stop: failure
  points: 50
solver: auto
branch: stable
solver_options: {}
output:
  curve: true
  summary: true
  report: true
  figures: true
  formats:
  - png
  shapes: 4
