"""Record the golden outputs that guard refactors (run once, before moving code).

``python tests/golden/make_golden.py`` writes ``tests/golden/golden.npz``: for every preset,
both boundary conditions, real and massless struts, physical and axial moments, the
transfer matrix H on a fixed grid, the natural frequencies and M, C, K; the Table 5
compliant-joint Hexapod 2; and a two-frequency time-domain validation of Hexapod 1 with its
error bound (:meth:`hexlin.timedomain.ValidationResult.error_bound`).
``tests/test_golden.py`` checks the linear models against it to 1e-12 relative and the time
domain within the sum of the recorded run's and the new run's error bounds.
"""

import dataclasses
import pathlib
import sys

import numpy as np

import hexlin

GRID = np.logspace(-1, 3, 41)
OUT = pathlib.Path(__file__).with_name("golden.npz")


def cases():
    """(key, manipulator, joint_moments) of every recorded linear model."""
    for name in ("hexapod1", "hexapod2", "hexapod3", "bipod"):
        for bc in ("pin-slider", "pin-pin"):
            for struts in ("real", "massless"):
                for moments in ("physical", "axial"):
                    m = hexlin.preset(name).with_bc(bc)
                    if struts == "massless":
                        m = m.massless()
                    yield f"{name}/{bc}/{struts}/{moments}", m, moments == "physical"


def compliant_case():
    """Hexapod 2 with the Table 5 planar joint at every base joint."""
    try:
        from hexlin.studies.planar_joint import table5_joint
    except ImportError:  # the layout before the restructure
        from hexlin.studies.planar_joint import table5_joint
    m = hexlin.preset("hexapod2")
    joint = table5_joint()
    links = tuple(dataclasses.replace(link, joint=joint) for link in m.links)
    return dataclasses.replace(m, links=links, name="hexapod2-table5")


def record(model, key, data):
    H = model.transfer_matrix(GRID).H
    data[f"{key}:H"] = H
    data[f"{key}:f_n"] = model.natural_frequencies()
    for name in ("M", "C", "K"):
        data[f"{key}:{name}"] = getattr(model, name)


def main():
    data = {"grid": GRID}
    for key, m, jm in cases():
        record(hexlin.linearize(m, joint_moments=jm), key, data)
    record(hexlin.linearize(compliant_case()), "compliant/table5", data)
    result = hexlin.validate(hexlin.preset("hexapod1"), [1.0, 31.6], ["Fx", "Fz"],
                             outputs=["Fx", "Fz"], executor="serial", progress=False)
    data["validate/H"] = result.H_time
    # an integrated result holds to its error bound, not to the bits of one release
    data["validate/bound"] = result.error_bound()
    np.savez_compressed(OUT, **data)
    print(f"wrote {OUT} ({len(data)} arrays)", file=sys.stderr)


if __name__ == "__main__":
    main()
