# Square against hexagonal contact over (v, omega) (seed paper Fig. 15).
name: phases_square_map
description: >
  At each (v, omega): the square lattice's stable optimum (rhombus or D4), the hexagonal one, and the
  lowest state that is stable and does not overlap its neighbours.
protocol: square_phase_map
omega: [3, 4, 6, 8]
reduced_volume: [0.86, 0.9, 0.94, 0.98]
resolutions: [13]
