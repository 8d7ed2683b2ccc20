"""What makes a package stand alone: its README, its build files (Makefile, CMake) and a
C example, all rendered from the manifest."""

from __future__ import annotations

from contract.manifest import NO_BOUND_TEXT

from . import controller
from .targets import C_DOUBLE, C_FLOAT, c_targets


def render_deliverables(env, manifest: dict, precision: str) -> dict[str, bytes]:
    """What makes the package stand alone: README, build files and an example, from the
    manifest."""
    robot = manifest["robot"]
    target = C_FLOAT if precision in ("float", "both") else C_DOUBLE
    kp = target.kernel_prefix(robot)
    work = controller.kernel_work(manifest, ("mass", "fk", "jacobian", "jacobian_dot"))
    plant_work = manifest["plant_step"]["work"]
    c_name = {"q": "q", "cs": "cs", "q_dot": "qd", "a_k": "a_k"}
    entries = {k["name"]: k for k in manifest["kernels"]}
    ref_calls = [{"name": f"{kp}{kname}", "out": out,
                  "args": [c_name[i["name"]] for i in entries[f"{robot}_{kname}"]["inputs"]]}
                 for kname, out in (("fk", "x_d"), ("jacobian", "J"), ("jacobian_dot", "Jd"))]
    q0, amplitude = _example_start(manifest["joints"])
    a_d = [float(p["value"]) for p in manifest["a_d"]]
    a_k = [float(a["value"]) for a in manifest["a_k"]]
    ctx = dict(
        robot=robot, P=robot.upper(), version=manifest["versions"]["manipgen"],
        precision=target.name, suffix=target.suffix, kp=kp, cos=target.cos, sin=target.sin,
        cp=target.controller_prefix(robot),
        p=len(a_d), nk=len(a_k), a_d=[repr(x) for x in a_d] or ["0.0"],
        a_k=[repr(x) for x in a_k] or ["0.0"], q0=[repr(x) for x in q0],
        amplitude=[repr(x) for x in amplitude],
        tau_max=[repr(float(j["torque_limit"])) if j["torque_limit"] else NO_BOUND_TEXT
                 for j in manifest["joints"]], no_bound=NO_BOUND_TEXT,
        sz_arg=work["arg"], sz_res=work["res"], sz_iw=max(1, work["iw"]),
        sz_w=max(1, work["w"]),
        plant_sz_iw=max(1, plant_work["iw"]), plant_sz_w=max(1, plant_work["w"]),
        plant_sz_arg=max(4, plant_work["arg"]), plant_sz_res=max(3, plant_work["res"]),
        ref_calls=ref_calls)
    builds = ", ".join(t.name for t in c_targets(precision))
    readme = env.get_template("package/README.md.j2").render(
        m=manifest, joints=", ".join(f"{j['name']} ({j['type']})" for j in manifest["joints"]),
        a_k_names=", ".join(a["name"] for a in manifest["a_k"]), builds=builds,
        has_double=precision in ("double", "both"), has_float=precision in ("float", "both"),
        suffix=target.suffix, cp=target.controller_prefix(manifest["robot"]))
    return {"README.md": readme.encode(),
            "example_main.c": env.get_template("package/example_main.c.j2").render(**ctx).encode(),
            "CMakeLists.txt": env.get_template("package/CMakeLists.txt.j2").render(**ctx).encode(),
            "Makefile": env.get_template("package/Makefile.j2").render(**ctx).encode()}


def _example_start(joints: list[dict]) -> tuple[list[float], list[float]]:
    """A pose away from the straight-arm singularity, inside the limits, and the
    amplitude of the example's joint path about it (the manifest's joints)."""
    q0, amp = [], []
    for i, joint in enumerate(joints):
        rev = joint["type"] == "revolute"
        q = (0.5 + 0.1 * i) * (-1) ** i if rev else 0.1
        lim = joint["position_limits"]
        if lim is not None and not lim[0] < q < lim[1]:
            q = 0.5 * (lim[0] + lim[1])
        q0.append(q)
        amp.append(0.1 if rev else 0.01)
    return q0, amp
