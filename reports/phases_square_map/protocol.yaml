name: phases_square_map
description: 'At each (v, omega): the square lattice''s stable optimum (rhombus or
  D4), the hexagonal one, and the lowest state that is stable and does not overlap
  its neighbours.

  '
protocol: square_phase_map
omega:
- 3.0
- 4.0
- 6.0
- 8.0
reduced_volume:
- 0.86
- 0.9
- 0.94
- 0.98
resolutions:
- 13
output:
  figures: true
  report: true
  formats:
  - png
