"""Reproduce ritz's `scenes/spin_up.toml` with Exudyn, as an independent reference.

The spin-up benchmark (Kane, Ryan & Banerjee 1987): a planar cantilever, L = 10 m,
rho_a = 1.2 kg/m, EI = 1.4e4 N m^2, clamped at radius 0 to a hub turning about the
inertial Z axis with the prescribed angle of `runtime/src/simulator/motion.rs`
(`Prescribed::SpinUp`, rate Omega = 6 rad/s, ramp T = 15 s):

    0 <= t <= T:  theta = (Omega T / 4 pi^2) (x^2/2 + cos x - 1),  x = 2 pi t / T
    t > T:        theta = Omega (t - T/2)

simulated for 20 s. The beam is 16 `ObjectBeamGeometricallyExact2D` elements (nodes
`NodeRigidBody2D`: x, y, phi); the first node is clamped to the hub by three
`CoordinateConstraint`s, x = 0, y = 0, phi = theta(t) (the last with an offset user
function). ritz's model is inextensible and shear-rigid (Euler-Bernoulli), so the axial
and shear stiffnesses here are simply made very stiff (EA = GA = 1e8 N). Solver:
`exu.SolveDynamic` with Exudyn's default generalized-alpha (spectral radius 0.9, the same
rho_inf as the scene), fixed step h = 0.01 (the scene itself uses 0.005), nothing written
to files; the tip position is recorded by a node sensor stored in memory. One solver
default is changed: Newton's absolute tolerance, 1e-10 -> 1e-5 (see NEWTON_ABS_TOL for
why; with the default, Newton stalls, the adaptive step shrinks to ~1e-6 s and the run
takes ~10 min, for about the same answer: 0.5737 m at 6.74 s with EA = GA = 1e9).

Prints one JSON object on stdout: the peak of |u2|, the tip displacement perpendicular
to the rotating beam axis (body e2), u2 = -sin(theta) X + cos(theta) Y, its time, the
final u2, and the wall time of `exu.SolveDynamic` alone and of the whole script.
With Exudyn 1.13.6: peak |u2| = 0.5739 m at t = 6.76 s (ritz: 0.5762 m at 6.77 s).

Run:  pip install -r tools/requirements.txt && python3 tools/exudyn_spin_up.py
Options (--elements, --step, --ea, --ga, --rho-i, --newton-abs-tol) vary the model for
convergence checks; `--help` lists them.
"""

import time

T_SCRIPT = time.perf_counter()

import argparse
import json
import math
import sys

import numpy as np
import exudyn as exu
from exudyn.itemInterface import (
    CoordinateConstraint,
    MarkerNodeCoordinate,
    NodePointGround,
    NodeRigidBody2D,
    ObjectBeamGeometricallyExact2D,
    SensorNode,
)

# The scene (scenes/spin_up.toml).
LENGTH = 10.0  # m
RHO_A = 1.2  # kg/m
EI = 1.4e4  # N m^2
RATE = 6.0  # rad/s
RAMP = 15.0  # s
DURATION = 20.0  # s

# The Exudyn model.
ELEMENTS = 16
STEP = 0.01  # s
EA = 1.0e8  # N: axial stiffness, "inextensible" (the benchmark's own EA is 2.8e7)
GA = 1.0e8  # N: shear stiffness, "shear-rigid"
# Rotary inertia per length, rho I. Euler-Bernoulli ritz has none, but Exudyn needs a
# non-singular mass matrix for the nodal rotations: the benchmark's aluminium section
# (rho = 3000 kg/m^3, I = 2e-7 m^4) gives 6e-4 kg m, i.e. (r_g / L)^2 = 5e-6: negligible.
RHO_I = 6.0e-4
# Newton's absolute residual tolerance (N, N m). Exudyn's default, 1e-10, lies below the
# round-off floor of this stiff beam's residual (~EA * 1e-14: a relative 1e-16 on
# positions of ~10 m, times EA / element length), while the hub barely moves at first
# (theta ~ t^4), so the relative goal (1e-8 of a ~1e-4 N initial residual) cannot be
# met either: Newton stalls and the adaptive step shrinks to ~1e-6 s, and a run takes
# ~10 minutes instead of under a second. 1e-5 N is ~5e-9 of the ~2e3 N centrifugal
# tension at the root; 1e-6 gives the same peak to 1e-8 m.
NEWTON_ABS_TOL = 1.0e-5


def theta(t):
    """Hub angle of ritz's `Prescribed::SpinUp` (motion.rs), series near t = 0."""
    if t < 0.0:
        return 0.0
    if t > RAMP:
        return RATE * (t - 0.5 * RAMP)
    x = 2.0 * math.pi * t / RAMP
    if abs(x) < 1.0:
        # g = sum_{k>=2} (-1)^k x^{2k} / (2k)!, as motion.rs (avoids cancellation)
        x2 = x * x
        term, g = x2 * x2 / 24.0, 0.0
        for k in range(2, 14):
            g += term
            term *= -x2 / ((2 * k + 1) * (2 * k + 2))
    else:
        g = 0.5 * x * x + math.cos(x) - 1.0
    return RATE * RAMP / (4.0 * math.pi**2) * g


def theta_dot(t):
    """Hub rate, the exact derivative of `theta`."""
    if t < 0.0:
        return 0.0
    if t > RAMP:
        return RATE
    x = 2.0 * math.pi * t / RAMP
    return RATE / (2.0 * math.pi) * (x - math.sin(x))


def build():
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()

    le = LENGTH / ELEMENTS
    nodes = [
        mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[i * le, 0.0, 0.0]))
        for i in range(ELEMENTS + 1)
    ]
    for i in range(ELEMENTS):
        mbs.AddObject(
            ObjectBeamGeometricallyExact2D(
                nodeNumbers=[nodes[i], nodes[i + 1]],
                length=le,
                massPerLength=RHO_A,
                crossSectionInertia=RHO_I,
                bendingStiffness=EI,
                axialStiffness=EA,
                shearStiffness=GA,
            )
        )

    ground = mbs.AddNode(NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    m_ground = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))

    def clamp(coordinate, **kwargs):
        m = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=coordinate))
        # Constraint: factor1 * q_m1 - q_m0 - offset = 0, i.e. q = offset (ground q = 0).
        return mbs.AddObject(CoordinateConstraint(markerNumbers=[m_ground, m], **kwargs))

    clamp(0)  # x = 0
    clamp(1)  # y = 0
    clamp(  # phi = theta(t)
        2,
        offsetUserFunction=lambda mbs, t, itemNumber, lOffset: theta(t),
        offsetUserFunction_t=lambda mbs, t, itemNumber, lOffset: theta_dot(t),
    )

    tip = mbs.AddSensor(
        SensorNode(
            nodeNumber=nodes[-1],
            outputVariableType=exu.OutputVariableType.Position,
            storeInternal=True,
            writeToFile=False,
        )
    )
    hub = mbs.AddSensor(
        SensorNode(
            nodeNumber=nodes[0],
            outputVariableType=exu.OutputVariableType.Rotation,
            storeInternal=True,
            writeToFile=False,
        )
    )
    mbs.Assemble()
    return sc, mbs, tip, hub


def main():
    global ELEMENTS, STEP, EA, GA, RHO_I, NEWTON_ABS_TOL
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--elements", type=int, default=ELEMENTS, help="beam elements")
    ap.add_argument("--step", type=float, default=STEP, help="time step h, s")
    ap.add_argument("--ea", type=float, default=EA, help="axial stiffness EA, N")
    ap.add_argument("--ga", type=float, default=GA, help="shear stiffness GA, N")
    ap.add_argument("--rho-i", type=float, default=RHO_I, help="rotary inertia rho I, kg m")
    ap.add_argument("--newton-abs-tol", type=float, default=NEWTON_ABS_TOL,
                    help="Newton absolute tolerance; 'default' behaviour is 1e-10")
    args = ap.parse_args()
    ELEMENTS, STEP = args.elements, args.step
    EA, GA, RHO_I, NEWTON_ABS_TOL = args.ea, args.ga, args.rho_i, args.newton_abs_tol

    exu.config.printToConsole = False  # stdout carries only the JSON
    sc, mbs, tip, hub = build()

    settings = exu.SimulationSettings()
    settings.timeIntegration.endTime = DURATION
    settings.timeIntegration.numberOfSteps = round(DURATION / STEP)
    settings.solution.file.write = False
    settings.solution.sensors.writePeriod = STEP
    settings.timeIntegration.verboseMode = 0
    settings.timeIntegration.newton.absoluteTolerance = NEWTON_ABS_TOL

    t0 = time.perf_counter()
    ok = exu.SolveDynamic(mbs, settings)
    solve_s = time.perf_counter() - t0

    data = mbs.GetSensorStoredData(tip)  # rows: t, X, Y, Z
    t, x, y = data[:, 0], data[:, 1], data[:, 2]
    th = np.array([theta(ti) for ti in t])
    u2 = -np.sin(th) * x + np.cos(th) * y
    i = int(np.argmax(np.abs(u2)))
    # The clamp works: the hub node's rotation follows theta(t).
    hub_data = mbs.GetSensorStoredData(hub)
    hub_err = float(np.max(np.abs(hub_data[:, 3] - np.array([theta(ti) for ti in hub_data[:, 0]]))))

    print(
        json.dumps(
            {
                "exudyn_version": exu.__version__,
                "solve_dynamic_ok": bool(ok),
                "elements": ELEMENTS,
                "step": STEP,
                "end_time_s": float(t[-1]),
                "samples": int(len(t)),
                "solve_dynamic_s": solve_s,
                "peak_tip_u2_m": float(u2[i]),
                "peak_abs_tip_u2_m": float(abs(u2[i])),
                "peak_time_s": round(float(t[i]), 9),
                "final_tip_u2_m": float(u2[-1]),
                "final_tip_u1_m": float(np.cos(th[-1]) * x[-1] + np.sin(th[-1]) * y[-1] - LENGTH),
                "hub_angle_max_error_rad": hub_err,
                "EA": EA,
                "GA": GA,
                "rho_I": RHO_I,
                "newton_abs_tol": NEWTON_ABS_TOL,
                "script_wall_s": time.perf_counter() - T_SCRIPT,
            }
        )
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
