#!/usr/bin/env python3
"""The FR3 model terms' reference for tools/perf/run.sh: Pinocchio (the `pin` package) on the
same URDF, against the terms the simulator builds its robot input and dynamics from
(franka-rs 0.4 `Model::from_urdf`, written by lab/examples/perf_model.rs).

    model_pinocchio.py check DIR           # every state: ours against Pinocchio; JSON line last
    model_pinocchio.py export DIR          # the model and states for model_pinocchio.cpp
    model_pinocchio.py time DIR CALLS      # each term CALLS times from Python; JSON out

DIR is what `perf_model write` made: model.json (payload, armature, F_T_EE, gravity) and
q, dq, pose, jacobian, mass, coriolis, gravity (.npy, f64).

The model: `pinocchio.buildModelFromUrdf(robot/fr3.urdf)` (the seven revolute joints
joint1..joint7 in URDF order, fixed joints folded into frames, the meshes not loaded), with
the payload added to joint 7's body at the flange frame `link8` as libfranka does it
(`RobotModel::updateInertiaIfNeeded`: `inertias[7] += placement(link8).act(Inertia(m, c, I))`);
gravity (0, 0, -9.81) m/s^2. Joint angles are the URDF's with no offset (the FR3 reports the
URDF's angles), E = flange (`F_T_EE = I`, the simulator's mount), so the end-effector frame is
`link8`. Terms compared, per state:
- pose:      `framesForwardKinematics`, `data.oMf[link8]`  vs ours `O_T_E`;
- jacobian:  `computeFrameJacobian(..., link8, LOCAL_WORLD_ALIGNED)` (linear rows first, at the
             frame's origin, world axes: libfranka's zero Jacobian) vs ours `J_E`;
- mass:      `crba` (upper triangle, mirrored; `model.armature` zero) vs ours `M(q)` without the
             simulator's armature;
- coriolis:  `nonLinearEffects - computeGeneralizedGravity` (= `C(q, dq) dq`, what libfranka's
             `coriolis` returns) vs ours; `computeCoriolisMatrix(q, dq) @ dq` reported beside;
- gravity:   `computeGeneralizedGravity` vs ours `g(q)`.
Each is judged by its largest absolute difference over all states and entries, against
TOLERANCE below (units of the term); the relative difference (over the largest magnitude of
the term at that state) is reported.

export: DIR/pin_model.txt, the same model joint by joint (placement in the parent joint's frame,
the RZ joint, the body's inertia with the payload) with the link8 frame and the states, for
tools/perf/model_pinocchio.cpp (Pinocchio in C++, timed without Python); `check` then also
judges the C++ build's terms (DIR/pin_cpp_terms.bin, when present) against ours.

time: each Pinocchio call timed alone from Python (perf_counter_ns around the call, the
inputs prepared beforehand): this includes the Python binding's dispatch and the conversion of
the NumPy arguments; a median per term.
"""

import argparse
import json
import os
import sys
import time

import numpy as np

try:
    import pinocchio as pin
except ImportError as e:
    sys.exit(f"error: Pinocchio is missing ({e}): tools/perf/run.sh installs tools/perf/requirements-model.txt into .venv-perf")

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
TERMS = ("pose", "jacobian", "mass", "coriolis", "gravity")
# Largest absolute difference allowed per term: m and dimensionless (pose), m/rad and 1
# (jacobian), kg m^2 (mass), N m (coriolis, gravity). Both sides evaluate the same rigid-body
# algorithms in f64; what differs is the order of operations.
TOLERANCE = {"pose": 1e-12, "jacobian": 1e-12, "mass": 1e-12, "coriolis": 1e-12, "gravity": 1e-12}


def build(d):
    cfg = json.load(open(os.path.join(d, "model.json")))
    model = pin.buildModelFromUrdf(os.path.join(ROOT, cfg["urdf"]))
    names = list(model.names)[1:]
    if model.nq != 7 or names != [f"joint{i}" for i in range(1, 8)]:
        sys.exit(f"error: the URDF's joints are {names} (nq {model.nq}), not joint1..joint7")
    fid = model.getFrameId(cfg["flange_link"])
    if fid >= model.nframes:
        sys.exit(f"error: no frame {cfg['flange_link']} in the URDF")
    frame = model.frames[fid]
    p = cfg["payload"]
    load = pin.Inertia(p["mass"], np.array(p["f_x_c"]), np.array(p["inertia_col_major"]).reshape(3, 3, order="F"))
    model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + frame.placement.act(load)
    model.gravity.linear = np.array(cfg["gravity"])
    if np.any(np.array(model.armature) != 0):
        sys.exit("error: the URDF gives Pinocchio an armature; the comparison assumes none")
    return model, model.createData(), fid, cfg


def terms(model, data, fid, q, dq):
    pin.framesForwardKinematics(model, data, q)
    pose = data.oMf[fid].homogeneous.copy()
    jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED).copy()
    m = pin.crba(model, data, q).copy()
    m = np.triu(m) + np.triu(m, 1).T
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    c = pin.nonLinearEffects(model, data, q, dq).copy() - g
    c_matrix = pin.computeCoriolisMatrix(model, data, q, dq) @ dq
    return {"pose": pose, "jacobian": jac, "mass": m, "coriolis": c, "gravity": g}, c_matrix


# Pinocchio's Symmetric3 storage order: xx, xy, yy, xz, yz, zz.
SYMMETRIC3 = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
SIZES = {"pose": (4, 4), "jacobian": (6, 7), "mass": (7, 7), "coriolis": (7,), "gravity": (7,)}


def export(d):
    model, _, fid, _ = build(d)
    q, dq = np.load(os.path.join(d, "q.npy")), np.load(os.path.join(d, "dq.npy"))
    num = lambda v: " ".join(f"{x:.17g}" for x in np.ravel(v))
    lines = [f"gravity {num(model.gravity.linear)}"]
    for j in range(1, model.njoints):
        if model.joints[j].shortname() != "JointModelRZ":
            sys.exit(f"error: joint {model.names[j]} is {model.joints[j].shortname()}, not a revolute z joint")
        m, inertia = model.jointPlacements[j], model.inertias[j]
        lines.append(f"joint {model.parents[j]} {num(m.rotation)} {num(m.translation)} {inertia.mass:.17g} "
                     f"{num(inertia.lever)} {num([inertia.inertia[i, j] for i, j in SYMMETRIC3])}")
    f = model.frames[fid]
    lines.append(f"frame {f.parentJoint} {num(f.placement.rotation)} {num(f.placement.translation)}")
    lines.append(f"states {len(q)}")
    lines += [f"{num(a)} {num(b)}" for a, b in zip(q, dq)]
    open(os.path.join(d, "pin_model.txt"), "w").write("\n".join(lines) + "\n")


def cpp_terms(d, n):
    path = os.path.join(d, "pin_cpp_terms.bin")
    if not os.path.exists(path):
        return None
    raw = np.fromfile(path, "<f8").reshape(n, -1)
    out, at = {}, 0
    for t in TERMS:
        size = int(np.prod(SIZES[t]))
        out[t] = raw[:, at:at + size].reshape((n,) + SIZES[t])
        at += size
    return out


def check(d):
    model, data, fid, cfg = build(d)
    load = lambda n: np.load(os.path.join(d, f"{n}.npy"))
    q, dq = load("q"), load("dq")
    ours = {t: load(t) for t in TERMS}
    n = len(q)
    cpp = cpp_terms(d, n)
    worst = {t: {"abs": 0.0, "rel": 0.0} for t in TERMS}
    worst_cm = 0.0
    for k in range(n):
        ref, c_matrix = terms(model, data, fid, q[k], dq[k])
        for t in TERMS:
            diff = np.abs(ours[t][k] - ref[t]).max()
            scale = max(np.abs(ref[t]).max(), 1e-300)
            worst[t]["abs"] = max(worst[t]["abs"], float(diff))
            worst[t]["rel"] = max(worst[t]["rel"], float(diff / scale))
        worst_cm = max(worst_cm, float(np.abs(ours["coriolis"][k] - c_matrix).max()))
    print(f"==> Pinocchio {pin.__version__} against ours (franka-rs Model::from_urdf) on {n} random joint states "
          f"(E = {cfg['flange_link']}, payload {cfg['payload']['mass']} kg)")
    failed = []
    for t in TERMS:
        ok = worst[t]["abs"] <= TOLERANCE[t]
        print(f"  {t:>9}: max abs {worst[t]['abs']:.2e}, max rel {worst[t]['rel']:.2e} "
              f"(tolerance {TOLERANCE[t]:.0e} abs){'' if ok else '  FAIL'}")
        if not ok:
            failed.append(t)
    print(f"  coriolis against computeCoriolisMatrix(q, dq) @ dq: max abs {worst_cm:.2e}")
    worst_cpp = None
    if cpp is not None:
        worst_cpp = {t: float(np.abs(cpp[t] - ours[t]).max()) for t in TERMS}
        print("  Pinocchio in C++ (model_pinocchio.cpp, the exported model) against ours: max abs "
              + ", ".join(f"{t} {v:.2e}" for t, v in worst_cpp.items()))
        failed += [f"{t} (C++)" for t in TERMS if worst_cpp[t] > TOLERANCE[t]]
    print(json.dumps({"check": {"states": n, "pinocchio": pin.__version__, "terms": worst,
                                "coriolis_matrix_abs": worst_cm, "cpp_abs": worst_cpp, "tolerance": TOLERANCE}}))
    if failed or worst_cm > TOLERANCE["coriolis"]:
        sys.exit(f"error: ours differs from Pinocchio beyond the tolerance: {', '.join(failed) or 'coriolis matrix'}")


def time_terms(d, calls):
    model, data, fid, _ = build(d)
    rng = np.random.default_rng(12)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    states = [(rng.uniform(lo, hi), rng.uniform(-1, 1, 7)) for _ in range(256)]
    lwa = pin.LOCAL_WORLD_ALIGNED
    calls_of = {
        "pose": lambda q, dq: pin.framesForwardKinematics(model, data, q),
        "jacobian": lambda q, dq: pin.computeFrameJacobian(model, data, q, fid, lwa),
        "mass": lambda q, dq: pin.crba(model, data, q),
        "coriolis": lambda q, dq: pin.nonLinearEffects(model, data, q, dq),
        "gravity": lambda q, dq: pin.computeGeneralizedGravity(model, data, q),
    }
    out = {}
    clock = time.perf_counter_ns
    for t, f in calls_of.items():
        warm = max(1, calls // 10)
        samples = []
        for i in range(warm + calls):
            q, dq = states[i % len(states)]
            t0 = clock()
            f(q, dq)
            dt = clock() - t0
            if i >= warm:
                samples.append(dt)
        samples.sort()
        out[t] = {"median_ns": samples[len(samples) // 2], "calls": calls}
    print(json.dumps(out))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("check")
    c.add_argument("dir")
    e = sub.add_parser("export")
    e.add_argument("dir")
    t = sub.add_parser("time")
    t.add_argument("dir")
    t.add_argument("calls", type=int)
    a = p.parse_args()
    if a.cmd == "check":
        check(a.dir)
    elif a.cmd == "export":
        export(a.dir)
    else:
        time_terms(a.dir, a.calls)


if __name__ == "__main__":
    main()
