"""Built-in cases: the dam break (any column, side and tank), Lobovský's tank, the hydrostatic tank,
an obstacle in the surge and a piston wavemaker."""
from __future__ import annotations

import numpy as np

from ..flow import FluidProperties
from ..probes import Front, PressureProbe, ResidualHeight, TimeScale, WaterLevel
from ..walls import Polyline, Wall, Walls, piston, rectangle, tank
from .model import Box, Case

__all__ = ["dam_break", "lobovsky", "hydrostatic", "dam_break_obstacle", "wavemaker",
           "gravity_current",
           "CASES", "get_case", "list_cases"]

WATER = dict(density=1000.0, viscosity=1.0e-3)


def _check_positive(**kw):
    for name, v in kw.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.number)):
            raise TypeError(f"{name} must be a number, got {type(v).__name__} {v!r}")
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be positive and finite, got {v!r}")


def _resolution(resolution):
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
        raise TypeError(f"resolution must be an integer, got {resolution!r}")
    if resolution < 2:
        raise ValueError(f"resolution must be >= 2, got {resolution}")
    return int(resolution)


def dam_break(resolution=20, column_width=0.146, column_height=0.292, tank_width=0.584,
              tank_height=None, side="left", wall="slip", T_end=3.0, t_end=None,
              probe_heights=(0.01, 0.05, 0.1), frames=30, g=9.81):
    """A water column released against one wall of an open tank (Koshizuka & Oka by default).

    Parameters
    ----------
    resolution : int
        Nodes across the column width: ``h = column_width / resolution``.
    column_width, column_height, tank_width : float
        Geometry (m); the default is Koshizuka & Oka's (``n² = 2``).
    tank_height : float, optional
        Height of the walls (m); default twice the column height, so the
        run-up on the far wall stays inside.
    side : {"left", "right"}
        The wall the column stands against; front and residual height are
        measured from it.
    wall : str or WallCondition
        Wall condition (``"slip"``, ``"noslip"`` or an instance).
    T_end : float
        End time in ``T = t sqrt(n² g / a)`` (3: the front reaches the far
        wall of the Koshizuka & Oka tank), unless ``t_end`` (s) is given.
    probe_heights : sequence of float
        Heights (m) of pressure probes on the far wall.
    """
    resolution = _resolution(resolution)
    _check_positive(column_width=column_width, column_height=column_height,
                    tank_width=tank_width, T_end=T_end)
    if column_width > tank_width:
        raise ValueError("the column is wider than the tank")
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    tank_height = 2.0 * column_height if tank_height is None else tank_height
    _check_positive(tank_height=tank_height)
    a, W = float(column_width), float(tank_width)
    n2 = column_height / a
    tscale = float(np.sqrt(n2 * g / a))
    t_end = T_end / tscale if t_end is None else t_end
    _check_positive(t_end=t_end)
    x0, wall_x, direction, far = (0.0, 0.0, 1, W) if side == "left" else (W - a, W, -1, 0.0)
    for y in probe_heights:
        _check_positive(probe_height=y)
        if y > tank_height:
            raise ValueError(f"probe height {y} m lies above the walls ({tank_height} m)")
    return Case(
        name="dam_break", kind="dam-break",
        walls=Walls([Wall(tank(W, tank_height), wall)]),
        regions=(Box((x0, 0.0), (x0 + a, float(column_height))),),
        fluid=FluidProperties(**WATER, gravity=(0.0, -g)), h=a / resolution, t_end=float(t_end),
        probes=(TimeScale("T", tscale), Front("Z", wall_x, direction, a),
                TimeScale("tau", float(np.sqrt(g / a))),
                ResidualHeight("H", wall_x, direction, float(column_height))),
        pressure_probes=tuple(PressureProbe(f"p_{y:g}m", (far, float(y)))
                              for y in probe_heights),
        frames=frames,
        geometry={"column_width": a, "column_height": float(column_height), "tank_width": W,
                  "tank_height": float(tank_height)},
        params={"resolution": resolution, "side": side, "n2": float(n2)},
        description=f"dam break: column {a:g} x {column_height:g} m at the {side} wall of a "
                    f"{W:g} m tank")


def lobovsky(resolution=30, T_end=8.0, wall="slip", frames=40, g=9.81):
    """Lobovský et al. (2014): H = 0.3 m column 0.6 m long in a 1.61 m tank, walls 0.6 m.

    Records the pressure at sensor 1 (far wall, 3 mm above the floor) and
    the water levels H1 (x = 0.300 m) and H3 (x = 1.114 m) over ``H``;
    ``h = H / resolution``, ``T = t sqrt(g/H)``.
    """
    resolution = _resolution(resolution)
    H = 0.3
    case = dam_break(resolution=2 * resolution, column_width=0.6, column_height=H,
                     tank_width=1.61, tank_height=0.6, wall=wall, T_end=1.0,
                     t_end=T_end / np.sqrt(g / H), probe_heights=(), frames=frames, g=g)
    tscale = float(np.sqrt(g / H))
    case.name = "lobovsky"
    case.probes = (TimeScale("T", tscale), WaterLevel("H1", 0.300, H), WaterLevel("H3", 1.114, H),
                   Front("Z", 0.0, 1, H))
    case.pressure_probes = (PressureProbe("p_sensor1", (1.61, 0.003)),)
    case.params = {"resolution": resolution, "side": "left", "T_end": T_end}
    case.description = "Lobovsky et al. (2014) dam break: H = 0.3 m, column 0.6 m, tank 1.61 m"
    return case


def hydrostatic(depth=0.1, resolution=20, t_end=1.0, frames=10, g=9.81):
    """Water of depth ``H`` at rest in an open tank ``2H`` wide with walls ``1.5 H`` high.

    Records the pressure at the middle of the floor (``ρ g H`` exactly at rest).
    """
    resolution = _resolution(resolution)
    _check_positive(depth=depth, t_end=t_end)
    H = float(depth)
    return Case(
        name="hydrostatic", kind="hydrostatic",
        walls=Walls([Wall(tank(2 * H, 1.5 * H), "slip")]),
        regions=(Box((0.0, 0.0), (2 * H, H)),),
        fluid=FluidProperties(**WATER, gravity=(0.0, -g)), h=H / resolution, t_end=float(t_end),
        probes=(TimeScale("tau", float(np.sqrt(g / H))),),
        pressure_probes=(PressureProbe("p_floor", (H, 0.0)),), frames=frames,
        geometry={"depth": H, "tank_width": 2 * H, "tank_height": 1.5 * H},
        params={"resolution": resolution}, description=f"hydrostatic tank, depth {H:g} m")


def dam_break_obstacle(resolution=20, obstacle=(0.35, 0.45, 0.06), **kw):
    """The dam break with a rectangular obstacle on the floor ``[x0, x1] x [0, height]``."""
    x0, x1, height = obstacle
    case = dam_break(resolution=resolution, **kw)
    if not (case.geometry["column_width"] < x0 < x1 < case.geometry["tank_width"]):
        raise ValueError(f"the obstacle [{x0}, {x1}] must lie between the column and the far wall")
    cond = case.walls.walls[0].condition
    case.walls = Walls([case.walls.walls[0], Wall(rectangle((x0, 0.0), (x1, height)), cond)])
    case.name = "dam_break_obstacle"
    case.kind = "dam-break-obstacle"
    case.geometry = {**case.geometry, "obstacle": [x0, x1, height]}
    case.description += f", obstacle [{x0:g}, {x1:g}] x [0, {height:g}] m"
    return case


def wavemaker(depth=0.1, length=0.6, resolution=10, stroke=0.02, speed=0.1, t_end=None,
              frames=10, g=9.81):
    """Water of depth ``H`` pushed by a piston (the left wall moving at ``speed`` for ``stroke``).

    The piston displaces ``stroke * H`` of fluid: once the waves settle the
    mean level is ``H (1 + stroke / (length − stroke))``.
    """
    resolution = _resolution(resolution)
    _check_positive(depth=depth, length=length, stroke=stroke, speed=speed)
    H, L = float(depth), float(length)
    t_end = 2 * stroke / speed if t_end is None else t_end
    h = H / resolution
    paddle = Wall(Polyline([[0.0, 2 * H], [0.0, 0.0]]), piston(stroke, speed=speed))
    floor = Wall(Polyline([[0.0, 0.0], [L, 0.0], [L, 2 * H]]), "slip")
    return Case(
        name="wavemaker", kind="wavemaker", walls=Walls([floor, paddle],
                                                       domain=((0.0, 0.0), (L, np.inf))),
        regions=(Box((0.0, 0.0), (L, H)),),
        fluid=FluidProperties(**WATER, gravity=(0.0, -g)), h=h, t_end=float(t_end),
        probes=(WaterLevel("level_far", L - 1.5 * h, H),), frames=frames,
        geometry={"depth": H, "tank_width": L, "stroke": stroke},
        params={"resolution": resolution, "speed": speed},
        description=f"piston wavemaker: depth {H:g} m, stroke {stroke:g} m at {speed:g} m/s")


def gravity_current(dx=0.01, length=1.0, depth=0.2, lock_length=0.2, rho_lock=1300.0,
                    rho_ambient=1000.0, t_end=2.2, frames=20, g=9.81):
    """Lock-release gravity current: dense fluid released into lighter fluid in a closed tank
    (two fluids: SPH only).

    Records the dense front ``x_front`` (m) from the lock wall; the SPH set-up
    (reflecting walls, reduced gravity, volume forms) is
    :func:`mfem_py.sph.gravity_current.lock_release_solver`'s.
    """
    _check_positive(dx=dx, length=length, depth=depth, lock_length=lock_length, t_end=t_end)
    if not lock_length < length:
        raise ValueError("lock_length must lie inside the tank")
    if not rho_lock > rho_ambient > 0:
        raise ValueError(f"need rho_lock > rho_ambient > 0, got {rho_lock}, {rho_ambient}")
    box = Polyline([[0.0, 0.0], [length, 0.0], [length, depth], [0.0, depth]], closed=True)
    return Case(
        name="gravity_current", kind="gravity-current", walls=Walls([Wall(box, "slip")]),
        regions=(Box((0.0, 0.0), (lock_length, depth), density=rho_lock),
                 Box((lock_length, 0.0), (length, depth), density=rho_ambient)),
        fluid=FluidProperties(density=rho_ambient, viscosity=0.0, gravity=(0.0, -g)), h=dx,
        t_end=float(t_end), probes=(Front("x_front", 0.0, 1, 1.0, density=rho_lock),),
        frames=frames,
        geometry={"length": length, "depth": depth, "lock_length": lock_length},
        params={"rho_lock": rho_lock, "rho_ambient": rho_ambient},
        description=f"lock release: {rho_lock:g} into {rho_ambient:g} kg/m3, tank {length:g} x "
                    f"{depth:g} m")


#: Built-in cases by name (``mfem-py run NAME``, ``mfem-py list``).
CASES = {"dam-break": dam_break, "lobovsky": lobovsky, "hydrostatic": hydrostatic,
         "dam-break-obstacle": dam_break_obstacle, "wavemaker": wavemaker,
         "gravity-current": gravity_current}


def get_case(name, **params):
    """The built-in case ``name`` (a key of :data:`CASES`) with ``params``."""
    if name not in CASES:
        raise ValueError(f"unknown case {name!r}; built-in cases: {', '.join(CASES)}")
    return CASES[name](**params)


def list_cases():
    """``(name, first docstring line)`` of the built-in cases."""
    return [(k, (f.__doc__ or "").strip().splitlines()[0]) for k, f in CASES.items()]
