name: bead_tension
description: 'A periodic chain of identical adhering cells, each touching two neighbours,
  pulled along its axis from 20 % compression to the point where the contacts open
  (pull-off).

  '
protocol: uniaxial_pull
lattice: chain
omega:
- 1.5
- 2.0
- 4.0
- 8.0
- 16.0
- 32.0
reduced_volume: null
load:
  measure: strain
  start: -0.2
  stop: failure
  points: 200
solver: analytic
branch: stable
solver_options: {}
output:
  curve: true
  summary: true
  report: true
  figures: true
  formats:
  - png
  - pdf
  shapes: 4
