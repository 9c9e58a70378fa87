name: hex_compression_area
description: 'The hexagonal lattice with the cell area fixed at reduced volume v =
  0.98, one cell per period, from the force-free state to tensile failure.

  '
protocol: hexagonal_compression
lattice: hexagonal
omega: 4.0
reduced_volume: 0.98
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
