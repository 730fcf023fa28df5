"""Lenses and optiland models shared by the optics tests (tests/optics/test_prescription*.py)."""
from __future__ import annotations

import math
from dataclasses import replace

import pytest

from camsim import lenses
from camsim.optics import prescription as P

MM = 1e-3
WL_UM = P.DESIGN_WAVELENGTH_NM * 1e-3


def aspheric_lenses() -> dict:
    """Two lenses with even aspheres for the comparisons: optiland's AsphericSinglet sample (N-SF11, R 20 mm,
    A2..A6 of optiland.samples.simple, behind a stop plane, at f/4 instead of its f/1.25), and the double Gauss
    with a conic (k = -0.6) and A4, A6 on its first surface and A4 on its last."""
    singlet = P.from_dict({"name": "asphere_singlet", "source": "optiland.samples.simple.AsphericSinglet", "surfaces": [
        {"radius_mm": 0, "thickness_mm": 0.0, "semi_aperture_mm": 4.0, "stop": True},
        {"radius_mm": 20.0, "thickness_mm": 7.0, "semi_aperture_mm": 14.0, "glass": "N-SF11",
         "aspheric_mm": [-2.248851e-4, -4.690412e-6, -6.404376e-8]},
        {"radius_mm": 0, "thickness_mm": 21.56201105, "semi_aperture_mm": 14.0}]})
    d = lenses.read("dgauss_50mm")
    s = list(d.surfaces)
    s[0] = replace(s[0], conic=-0.6, aspheric_m=(0.0, 2e-6 / MM ** 3, -1e-9 / MM ** 5))
    s[-1] = replace(s[-1], aspheric_m=(0.0, 5e-6 / MM ** 3))
    return {"asphere_singlet": singlet, "dgauss_asphere": replace(d, surfaces=tuple(s), name="dgauss_asphere")}


def optiland_lens(lens: P.Prescription, max_field_deg: float, aiming: str):
    be = pytest.importorskip("optiland.backend")
    from optiland.materials import AbbeMaterial, IdealMaterial
    from optiland.optic import Optic
    from optiland.physical_apertures import RadialAperture

    op = Optic()
    op.surfaces.add(index=0, radius=be.inf, thickness=be.inf)
    for i, s in enumerate(lens.surfaces, 1):
        g = s.glass
        material = "air" if g is None else IdealMaterial(g.n_d) if math.isinf(g.v_d) else \
            AbbeMaterial(g.n_d, g.v_d, model="buchdahl")
        asphere = {} if not s.aspheric else {
            "surface_type": "even_asphere", "conic": s.conic,
            "coefficients": [a * MM ** (1 + 2 * j) for j, a in enumerate(s.aspheric_m)]}   # mm^(1 - 2i)
        op.surfaces.add(index=i, radius=be.inf if math.isinf(s.radius_m) else s.radius_m / MM,
                        thickness=s.thickness_m / MM, material=material, is_stop=s.stop,
                        aperture=RadialAperture(r_max=s.semi_aperture_m / MM), **asphere)
    op.surfaces.add(index=len(lens.surfaces) + 1)
    op.set_aperture(aperture_type="float_by_stop_size", value=2 * lens.surfaces[lens.stop_index].semi_aperture_m / MM)
    op.fields.set_type(field_type="angle")
    op.fields.add(y=0.0)
    op.fields.add(y=max_field_deg)
    op.wavelengths.add(value=WL_UM, is_primary=True)
    op.ray_tracer.set_aiming(aiming)
    return op


