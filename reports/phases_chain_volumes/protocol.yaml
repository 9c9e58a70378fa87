name: phases_chain_volumes
description: 'Staircase, D2 and zig-zag of the periodic bead chain (two cells per
  period) at omega = 4 for several v: where the two pitchforks and the D2 optimum
  sit relative to R_s (Eq. 44), the energies and the barrier.

  '
protocol: chain_volumes
omega: 4.0
reduced_volume:
- 0.6
- 0.7
- 0.75
- 0.8
- 0.85
- 0.9
resolutions:
- 17
output:
  figures: true
  report: true
  formats:
  - png
