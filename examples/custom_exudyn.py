"""Extend the finger in your own Exudyn script: a soft pad under the fingertip that the finger presses.

The model is built by exufinger, then plain Exudyn items are added to its ``mbs``: a marker at the
fingertip (``FingerModel.marker``, which attaches to a phalanx on either chain), a ground marker, and a
Cartesian spring-damper that acts only vertically (a soft support 10 mm below the relaxed fingertip). The
run uses exufinger's own stepping and recording.
"""

from __future__ import annotations

import numpy as np
from exudyn.itemInterface import CartesianSpringDamper, MarkerBodyPosition, ObjectGround

import exufinger as ef
from exufinger.model.kinematics import fingertip


def add_pad(model: ef.FingerModel, stiffness: float = 200.0) -> None:
    """Add the pad to a built ``model``: a vertical spring [N/m] from 10 mm below the relaxed fingertip to the
    fingertip (a marker that works on either ``simulation.chain``), then assemble again."""
    mbs, params = model.mbs, model.params
    tip0 = fingertip(params, np.radians(params.initial.angles_deg()))
    ground = mbs.AddObject(ObjectGround(referencePosition=[tip0[0], tip0[1] - 0.01, 0.0]))
    m_ground = mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0]))
    m_tip = model.marker("distal", (params.segment.distal.length, 0.0))
    mbs.AddObject(
        CartesianSpringDamper(
            markerNumbers=[m_ground, m_tip],
            stiffness=[0.0, stiffness, 0.0],
            damping=[0.0, 0.5, 0.0],
            offset=[0.0, 0.01, 0.0],
        )
    )
    mbs.Assemble()


def run(stiffness: float = 200.0, show: bool = False) -> ef.Result:
    """Fig. 6 shortening against a vertical spring [N/m] attached below the fingertip; returns the Result."""
    params = ef.scenario_params("fig6-passive")
    result = ef.run_params(params, "fig6-with-pad", customize=lambda model: add_pad(model, stiffness))
    if show:
        import matplotlib.pyplot as plt

        from exufinger.visual import plot_angles

        plot_angles(result)
        plt.show()
    return result


if __name__ == "__main__":
    r = run(show=False)
    print(r.summary())
