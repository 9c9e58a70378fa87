# Equal biaxial pressure on a square lattice (seed paper Fig. 2b/e and Fig. 5).
name: square_pressure
description: >
  A square lattice of identical adhering cells, each touching four neighbours, loaded by an
  equal biaxial pressure from compression (area strain -0.05) to tensile failure.
protocol: biaxial_pressure
lattice: square
omega: [1.5, 2, 4, 8, 16, 32]
load:
  measure: area_strain
  start: -0.05
  stop: failure
  points: 200
solver: analytic
output:
  shapes: 4
