"""Named option sets of the MFEM solver, chosen by name as pyamg chooses its strategies.

``"default"`` is the solver's own configuration (free-slip walls in the built-in
cases). ``"friction"`` is the scheme for wall loads after an impact
(docs/impact.md): the log-law wall function brakes the floor layer whose
inviscid stagnation head otherwise raises the wall pressure, the dense-node
merge removes the nodes that the braked layer piles up, the spacing floor
pushes the pairs the merge leaves, mostly free-surface ones, to 0.5 h, the
volume relaxation restores the whole volume deficit every step (the contacts
that re-tessellation makes after the impact add area every step, faster than
a tenth per step restores it), and drops meeting a side wall take no solved
wall pressure (which kicked them down the wall faster than they fell).
``"sheet"`` is the friction scheme with the run-up sheet treated so that it
stays in a tank whose walls it climbs: the solved wall rows beside a one-node
sheet limited to ``|p| <= 2 rho g h`` (their pressure swings kick the sheet
off the wall), a node passing a wall top within 4 h (the sheet's thickness)
losing its velocity into the wall, and insertion kept away from the free
surface (which fed the sheet). Its measured figures and failures are in
docs/impact.md ("The spacing floor at the wall tops").
"""
from __future__ import annotations

__all__ = ["SCHEMES", "CASE_OPTIONS", "split_options", "scheme_options"]

#: Scheme name -> options (case options and :class:`~mfem_py.flow.FlowConfig` fields).
SCHEMES = {
    "default": {},
    "friction": {"wall": "wallfunction", "dense_beta": 0.5, "spread_gamma": 0.5,
                 "volume_relax": 1.0, "drop_film": True},
}
SCHEMES["sheet"] = {**SCHEMES["friction"], "sheet_pressure": 2.0, "wall_separation": 4.0,
                    "insert_surface": False}

#: Options that belong to the case (its walls' condition), not to the flow solver.
CASE_OPTIONS = ("wall",)


def split_options(options):
    """``(case_options, flow_options)``: the :data:`CASE_OPTIONS` among ``options`` and the rest."""
    return ({k: v for k, v in options.items() if k in CASE_OPTIONS},
            {k: v for k, v in options.items() if k not in CASE_OPTIONS})


def scheme_options(name):
    """``(case_options, flow_options)`` of the scheme ``name`` (ValueError if unknown)."""
    if name not in SCHEMES:
        raise ValueError(f"unknown scheme {name!r}; schemes: {', '.join(SCHEMES)}")
    return split_options(SCHEMES[name])
