"""Surface Evolver cross-check for the periodic chain cell (optional; needs ``evolver-nox``).

One cell of the chain: a closed curve of length 2*pi between the walls x = -R/2 and x = +R/2,
bending energy (1/2) * integral of k^2 ds, and adhesion -omega/2 per unit length of each of its
two contacts (its share of -omega * B for a contact of length B shared by two cells, eq. (1)
of the seed paper).  The symmetric cell's energy is ``bending - omega * B``, B one contact
length: virtlab's per-cell energy (at the optimum 2 pi sqrt(omega) - pi omega).

Discretisation (Surface Evolver string model, linear polygon):

* each contact is ONE straight edge (``no_refine``) whose ends, the detachment points, slide on
  the wall as an equality constraint; its length is an unknown of the minimisation and carries
  the adhesion energy, so the contact cannot peel open vertex by vertex (free vertices carry no
  wall constraint: one-sided walls under ``hessian`` lost convergence; the end check makes sure
  no free vertex is outside the walls);
* bending: ``sqcurve_string_marked`` on the free edges (its value is int k^2 ds, hence modulus
  1/2; it is zero at the detachment points), plus at each detachment point the free side's
  share of the curvature jump, ``(2 a + a^2/3) / (s/2)`` with a = 1 - cos t, t the angle between
  wall and first free edge, s its length: the sqcurve formula without the contact edge's half;
* length fixed to 2*pi (``edge_length``), gauge y-centring of the detachment points;
* area pi*v (optional) by its pressure: energy -p * area, p by secant steps on the area
  (continued from p = 0 at the first level fine enough to reach the area, then corrected at each
  finer level), E(v) = min(E - p A) + p pi v.  A fixed ``edge_area`` constraint fails near the
  stadium limit v -> R - R^2/4, where its gradient and the length gradient become parallel;
* start from the stadium, refine with ``r`` (new vertices moved onto the 4-point interpolant),
  relax each level with ``hessian_seek`` (``hessian_normal`` on, so vertices do not slide).

The energy converges as h^2.  :func:`chain_cell_energy` raises :class:`EvolverError` if Evolver
reports an error, a Newton solve does not converge, the area cannot be reached (a fold of A(p),
or a polygon too coarse to enclose it), or the result line is missing.
"""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass

__all__ = ["EvolverError", "EvolverRun", "find_evolver", "chain_cell_energy", "chain_cell_fe"]

# long double first: as fast for the free cell, 2-5x faster for the fixed-area cell at >= 8194
# vertices (the double build hits its round-off floor and retries pressure steps)
_BINARIES = ("evolver-nox-ld", "evolver-ogl-ld", "evolver", "evolver-nox-d", "evolver-ogl-d")
_MIN_EDGES_PER_ARC = 4
_RESULT = re.compile(r"^VIRTLAB_RESULT (.*)$", re.M)


class EvolverError(RuntimeError):
    """Surface Evolver failed, or its output could not be trusted."""


@dataclass(frozen=True)
class EvolverRun:
    energy: float           # per cell: (1/2) int k^2 ds - omega * (B_left + B_right) / 2
    seconds: float          # wall time of the evolver process alone
    vertices: int           # polygon vertices (4 of them detachment points)
    fe_text: str            # the datafile, command script in its read section
    contact_length: float   # mean of the two contact lengths
    reduced_volume: float   # enclosed area / pi
    pressure_difference: float | None  # virtlab's dp = -dE/dA (None without area constraint)
    residual: float         # |energy change| in the last Newton step
    output: str             # evolver's stdout and stderr


def find_evolver() -> str | None:
    """Path of a Surface Evolver binary (``$EVOLVER`` first), or None."""
    env = os.environ.get("EVOLVER")
    if env:
        return shutil.which(env)
    for name in _BINARIES:
        path = shutil.which(name)
        if path:
            return path
    return None


def _levels(vertices: int) -> tuple[int, int]:
    """(edges per free arc at the start, refinements) for a polygon of ``vertices`` vertices."""
    if vertices % 2 or vertices < 2 * _MIN_EDGES_PER_ARC + 2:
        raise ValueError(f"vertices must be even and >= {2 * _MIN_EDGES_PER_ARC + 2}, got {vertices}")
    edges, refinements = (vertices - 2) // 2, 0
    while edges % 2 == 0 and edges // 2 >= _MIN_EDGES_PER_ARC:
        edges, refinements = edges // 2, refinements + 1
    return edges, refinements


def _kink(sign: int) -> str:
    """Free side's bending at a detachment point; ``sign`` is the contact edge's y direction."""
    c = f"({sign}*x4/sqrt(x3^2+x4^2))"
    return f"2*(2*(1-{c}) + (1-{c})^2/3)/sqrt(x3^2+x4^2)"


def chain_cell_fe(omega: float, spacing: float, vertices: int,
                  reduced_volume: float | None = None) -> str:
    """The datafile (geometry + command script in ``read``) for one chain cell."""
    if not 0 < spacing < 2:
        raise ValueError(f"spacing must lie in (0, 2) for a stadium start, got {spacing}")
    if reduced_volume is not None and not 0 < reduced_volume < spacing - spacing**2 / 4:
        raise ValueError(f"v = {reduced_volume} is not below the stadium limit R - R^2/4 "
                         f"= {spacing - spacing**2 / 4:.9g} at R = {spacing}")
    m, refinements = _levels(vertices)
    r, half = spacing / 2, math.pi * (1 - spacing / 2) / 2   # stadium: radius R/2, contact pi(1-R/2)
    f = "{:.17g}".format
    # counter-clockwise: right contact (up), top arc, left contact (down), bottom arc
    pts = [(r, -half, "constraint 1 ycentre wall 1"), (r, half, "constraint 1 ycentre wall 1")]
    pts += [(r * math.cos(math.pi * k / m), half + r * math.sin(math.pi * k / m), "")
            for k in range(1, m)]
    pts += [(-r, half, "constraint 2 ycentre wall 1"), (-r, -half, "constraint 2 ycentre wall 1")]
    pts += [(-r * math.cos(math.pi * k / m), -half - r * math.sin(math.pi * k / m), "")
            for k in range(1, m)]
    n = len(pts)
    contact = {0, m + 1}                       # edge i joins vertex i and i+1
    kinks = {1: "kinkr", n - 1: "kinkr", m: "kinkl", m + 2: "kinkl"}
    lines = [
        f"// virtlab chain cell: omega={f(omega)} R={f(spacing)} v={reduced_volume} vertices={vertices}",
        "string", "space_dimension 2",
        f"parameter halfr = {f(r)}",
        "define edge attribute sqcurve_string_mark integer  // 1 on free edges",
        "define vertex attribute wall integer  // 1 on the detachment points",
        "// saved coordinates: sx,sy current, px,py previous pressure step, zx,zy level start",
        *[f"define vertex attribute {a} real" for a in ("sx", "sy", "px", "py", "zx", "zy")],
        "constraint 1 // right wall", "formula: x = halfr",
        "constraint 2 // left wall", "formula: x = -halfr",
        "quantity bend energy modulus 0.5 method sqcurve_string_marked global",
        "quantity kinkr energy modulus 0.5 method edge_general_integral",
        f"scalar_integrand: {_kink(+1)}",
        "quantity kinkl energy modulus 0.5 method edge_general_integral",
        f"scalar_integrand: {_kink(-1)}",
        f"quantity adhesion energy modulus {f(-omega / 2)} method edge_length",
        f"quantity perimeter fixed = {f(2 * math.pi)} method edge_length global",
        "quantity enclosed info_only method edge_area global",
        "// area by its pressure: energy -p * area (modulus -p), p found by secant steps",
        "quantity push energy modulus 0 method edge_area global",
        "// gauge: the cell may slide along the walls; centre the detachment points on y = 0",
        "quantity ycentre fixed = 0 method vertex_scalar_integral",
        "scalar_integrand: y",
        "", "vertices",
    ]
    lines += [f"{i + 1} {f(x)} {f(y)} {c}".rstrip() for i, (x, y, c) in enumerate(pts)]
    lines += ["", "edges"]
    for i in range(n):
        a, b = i + 1, (i + 1) % n + 1
        if i in contact:
            lines.append(f"{i + 1} {a} {b} density 0 no_refine adhesion constraint {1 if i == 0 else 2}")
        else:
            lines.append(f"{i + 1} {a} {b} density 0 sqcurve_string_mark 1 {kinks.get(i, '')}".rstrip())
    target = "" if reduced_volume is None else f(math.pi * reduced_volume)
    lines += ["", "read", _SCRIPT.format(refinements=refinements, target=target or "0",
                                          fixed=1 if target else 0, p_cap="1e4")]
    return "\n".join(lines) + "\n"


_SCRIPT = """\
hessian_normal on
// the kink terms sit on the free edges next to the detachment points (vertices on 1 or 2)
vl_rekink := {{
  unset edge kinkr;
  unset edge kinkl;
  foreach vertex vv where on_constraint 1 do
    foreach vv.edge ee where ee.sqcurve_string_mark == 1 do set ee kinkr;
  foreach vertex vv where on_constraint 2 do
    foreach vv.edge ee where ee.sqcurve_string_mark == 1 do set ee kinkl;
}}
// the vertex at the other end of edge eid from vertex vid
function integer vl_next(integer vid, integer eid) {{
  return edge[eid].vertex[1].id + edge[eid].vertex[2].id - vid;
}}
// seen from vertex vid, the vertex two edges beyond its neighbour nb
function integer vl_beyond(integer vid, integer nb) {{
  local mid, res;
  foreach vertex[nb].edge ee do {{ if vl_next(nb, ee.id) != vid then mid := vl_next(nb, ee.id) }};
  foreach vertex[mid].edge ee do {{ if vl_next(mid, ee.id) != nb then res := vl_next(mid, ee.id) }};
  return res;
}}
// after r: put each new vertex (id > nold) on the 4-point interpolant of the old vertices
// around it (3-point next to a detachment point) instead of on the chord
procedure vl_smooth(integer nold) {{
  local c1, c2, d1, d2, cc;
  foreach vertex mm where id > nold do {{
    c1 := 0;
    foreach mm.edge ee do {{
      if c1 == 0 then c1 := vl_next(mm.id, ee.id) else c2 := vl_next(mm.id, ee.id) }};
    if vertex[c2].wall then {{ cc := c1; c1 := c2; c2 := cc }};
    d2 := vl_beyond(mm.id, c2);
    if vertex[c1].wall then {{
      mm.x := (3*vertex[c1].x + 6*vertex[c2].x - vertex[d2].x) / 8;
      mm.y := (3*vertex[c1].y + 6*vertex[c2].y - vertex[d2].y) / 8;
    }} else {{
      d1 := vl_beyond(mm.id, c1);
      mm.x := (9*(vertex[c1].x + vertex[c2].x) - vertex[d1].x - vertex[d2].x) / 16;
      mm.y := (9*(vertex[c1].y + vertex[c2].y) - vertex[d1].y - vertex[d2].y) / 16;
    }};
  }};
  recalc;
}}
// Newton to convergence: stops at a change of 1e-12 relative or when the change stops
// shrinking (the round-off floor); vl_good := 1 if it converged to a sane state
last_change := 1e30
procedure vl_relax(integer maxsteps) {{
  local kk, en0, before;
  before := 1e30;
  for ( kk := 1 ; kk <= maxsteps ; kk += 1 ) {{
    en0 := total_energy;
    hessian_seek;
    last_change := abs(total_energy - en0);
    if kk > 3 and last_change <= 1e-12 * (1 + abs(total_energy)) then break;
    if kk > 6 and last_change > 0.5 * before then break;
    before := last_change;
  }};
  vl_good := total_energy == total_energy and abs(perimeter.value - perimeter.target) <= 1e-9
    and last_change <= 1e-9 * (1 + abs(total_energy))
    and min(edge where sqcurve_string_mark == 0, length) > 0;
}}
// stage 1: restart of a level at p = 0 failed, 2: relaxing a level failed
procedure vl_fail(integer stage) {{
  errprintf "VIRTLAB_FAIL stage %d: energy %.17g, length %.17g, last change %.3g, contact %.6g\\n",
    stage, total_energy, perimeter.value, last_change, min(edge where sqcurve_string_mark == 0, length);
  quit 3;
}}
// area: energy -p * area, with p found by secant steps on the area (at most dp_max at a time,
// with the last step's change of the coordinates as predictor: px, py previous state, sx, sy
// current); a step whose Newton solve fails is undone and retried shorter.  The first level at
// which the area is reached sets p (a level too coarse to reach it is reset to p = 0, saved in
// zx, zy); finer levels correct p.  vl_reached := 1 when the area is met.
area_goal := {target}
p_cur := 0
vl_reached := 0
procedure vl_pressure(integer maxsteps) {{
  local jj, p_want, p_step, p_prev, a_prev, a_cur, have_prev, dp_max, ratio;
  have_prev := 0; ratio := 0;
  if p_cur == 0 then dp_max := 1 else dp_max := 0.01 * abs(p_cur);
  a_cur := enclosed.value;
  set vertex px x; set vertex py y;
  for ( jj := 1 ; jj <= maxsteps ; jj += 1 ) {{
    if abs(a_cur - area_goal) <= 1e-11 * area_goal then break;
    if a_cur < area_goal then p_want := p_cur + dp_max else p_want := p_cur - dp_max;
    if have_prev then if (a_cur - a_prev) * (p_cur - p_prev) > 0 then
      p_want := p_cur + (area_goal - a_cur) * (p_cur - p_prev) / (a_cur - a_prev);
    p_step := p_want - p_cur;
    if p_step > dp_max then p_step := dp_max;
    if p_step < -dp_max then p_step := -dp_max;
    if abs(p_cur + p_step) > {p_cap} then break;
    set vertex sx x; set vertex sy y;
    if have_prev then {{
      ratio := p_step / (p_cur - p_prev);
      set vertex x sx + ratio * (sx - px); set vertex y sy + ratio * (sy - py); recalc;
    }};
    push.modulus := -(p_cur + p_step);
    vl_relax(20);
    printf "VIRTLAB_PRESSURE vertices=%d p=%.17g v=%.17g ok=%d\\n", vertex_count, p_cur + p_step,
      enclosed.value / pi, vl_good;
    if vl_good then {{
      p_prev := p_cur; a_prev := a_cur; have_prev := 1;
      p_cur := p_cur + p_step; a_cur := enclosed.value; dp_max := 1.5 * dp_max;
      set vertex px sx; set vertex py sy;
    }} else {{
      set vertex x sx; set vertex y sy; push.modulus := -p_cur; recalc;
      dp_max := abs(p_step) / 3;
      if dp_max < 1e-7 * (1 + abs(p_cur)) then break;
    }};
  }};
  vl_reached := abs(a_cur - area_goal) <= 1e-11 * area_goal;
}}
// relax a level (just loaded or refined); with the area fixed, first correct the p carried
// from the coarser level, else (or if that fails) restart the pressure continuation at p = 0;
// a level too coarse to reach the area goes on at p = 0 (state saved in zx, zy)
procedure vl_level(integer final) {{
  set vertex zx x; set vertex zy y;
  vl_relax(40);
  if {fixed} then {{
    if vl_good and p_cur != 0 then vl_pressure(60) else vl_reached := 0;
    if not vl_reached then {{
      set vertex x zx; set vertex y zy; p_cur := 0; push.modulus := 0; recalc;
      vl_relax(40); if not vl_good then vl_fail(1);
      set vertex zx x; set vertex zy y;
      vl_pressure(60);
      if not vl_reached then {{
        if final then {{
          errprintf "VIRTLAB_FAIL area %.17g not reached at %d vertices: %.17g at p = %.17g\\n",
            area_goal, vertex_count, enclosed.value, p_cur;
          quit 3 }};
        set vertex x zx; set vertex y zy; p_cur := 0; push.modulus := 0; recalc; vl_relax(40);
      }};
    }};
  }};
  if not vl_good then vl_fail(2);
}}
vl_run := {{
  local lev, nold;
  g 2;   // sets the Lagrange multipliers for the first Newton step
  vl_level({refinements} == 0);
  for ( lev := 1 ; lev <= {refinements} ; lev += 1 ) {{
    nold := vertex_count; r; vl_rekink; vl_smooth(nold);
    vl_level(lev == {refinements});
  }};
  if max(vertex where wall == 0, abs(x)) > halfr then {{
    errprintf "VIRTLAB_FAIL the free curve crosses a wall\\n"; quit 3 }};
  cell_energy := total_energy;
  if {fixed} then {{
    // E(area_goal) = min (E - p A) + p area_goal, to second order in the area residual
    cell_energy := total_energy + p_cur * area_goal;
  }};
  printf "VIRTLAB_RESULT energy=%.17g contact=%.17g area=%.17g pressure=%.17g residual=%.17g vertices=%d\\n",
    cell_energy, sum(edge where sqcurve_string_mark == 0, length) / 2, enclosed.value / pi,
    p_cur, last_change, vertex_count;
  quit 0;
}}
vl_run
"""


def chain_cell_energy(omega: float, spacing: float, vertices: int,
                      reduced_volume: float | None = None, timeout: float = 600,
                      binary: str | None = None) -> EvolverRun:
    """Energy per cell of the symmetric chain cell at spacing R, from Surface Evolver.

    ``vertices`` counts polygon vertices, 2 + 2 * m * 2**k with m >= 4 free edges per arc at the
    start and k refinements (66, 130, ..., 8194 for m = 4).  ``reduced_volume`` v fixes the area
    to pi * v.  ``binary`` defaults to :func:`find_evolver`.  Raises :class:`EvolverError`.
    """
    binary = binary or find_evolver()
    if binary is None:
        raise EvolverError("Surface Evolver not found (apt-get install evolver-nox)")
    fe = chain_cell_fe(omega, spacing, vertices, reduced_volume)
    with tempfile.TemporaryDirectory(prefix="virtlab-se-") as tmp:
        path = os.path.join(tmp, "chain.fe")
        with open(path, "w") as fh:
            fh.write(fe)
        start = time.perf_counter()
        try:
            proc = subprocess.run([binary, "-x", path], stdin=subprocess.DEVNULL, capture_output=True,
                                  text=True, timeout=timeout, cwd=tmp)
        except subprocess.TimeoutExpired as exc:
            raise EvolverError(f"evolver did not finish in {timeout} s") from exc
        seconds = time.perf_counter() - start
    out = proc.stdout + proc.stderr
    found = _RESULT.findall(proc.stdout)
    bad = re.search(r"^(VIRTLAB_FAIL|ERROR).*$", out, re.M)
    if proc.returncode != 0 or bad or len(found) != 1:
        why = bad.group(0) if bad else f"exit code {proc.returncode}, {len(found)} result lines"
        raise EvolverError(f"evolver failed: {why}\n--- output tail ---\n{out[-3000:]}")
    values = dict(item.split("=") for item in found[0].split())
    return EvolverRun(
            energy=float(values["energy"]), seconds=seconds, vertices=int(values["vertices"]), fe_text=fe,
        contact_length=float(values["contact"]), reduced_volume=float(values["area"]),
        pressure_difference=-float(values["pressure"]) if reduced_volume is not None else None,
        residual=float(values["residual"]), output=out)
