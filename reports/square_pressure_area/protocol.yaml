name: square_pressure_area
description: 'The square lattice with the cell area fixed at reduced volume v = 0.95
  (paper Fig. 15a uses v = 0.94 at omega = 4), one cell per period, from the force-free
  state to tensile failure (the optimum sits on the feasibility edge, so there is
  no room to compress).

  '
protocol: biaxial_pressure
lattice: square
omega: 4.0
reduced_volume: 0.95
load:
  measure: area_strain
  start: 0.0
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
