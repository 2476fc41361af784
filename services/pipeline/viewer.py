"""The job viewer: one self-contained HTML page (three.js r111 inlined from ``common/assets/three``, every
mesh and point inlined as base64; no network) showing a finished job in the robot's base frame — tool and
target meshes, the table, the three regions, the grasp and key poses as gripper frames, and the Panda
following the planned trajectory (play / pause, a time slider), with orbit / pan / zoom about the scene.

The first view is the observing camera itself (its pose and intrinsics), so the page lines up with the
RGB image. numpy only (the forward kinematics are ``common.robot.Kinematics``): the gateway builds it for
``GET /v1/jobs/{id}/view`` and ``grow2 demo`` writes it as ``view.html``.
"""

from __future__ import annotations

import base64
import json
from functools import lru_cache
from pathlib import Path

import numpy as np

from services.common.camera import transform_points
from services.common.robot import Kinematics
from services.pipeline.report import plan_verdict

ASSETS = Path(__file__).resolve().parents[1] / "common" / "assets" / "three"
SCRIPTS = ("three.min.js", "OrbitControls.js", "STLLoader.js", "PLYLoader.js")
# Region colours (RGB 0–255), also the overlay's; meshes and the table are drawn in muted colours.
REGION_COLORS = {
    "tool_grasp": (40, 200, 80),
    "tool_function": (230, 60, 50),
    "target_function": (50, 120, 240),
}
MESH_COLORS = {"tool": (235, 150, 40), "target": (170, 90, 200)}
MAX_REGION_POINTS = 20_000  # per region, drawn (the page stays light; the .npz has them all)


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode()


@lru_cache(maxsize=1)
def kinematics() -> Kinematics:
    """The Panda's kinematics, parsed once per process (the viewer and the recording share them)."""
    return Kinematics()


@lru_cache(maxsize=1)
def _scripts() -> str:
    return "\n".join(
        f"<script>/* {n} (three.js r111, MIT: LICENSE.txt beside it) */\n{(ASSETS / n).read_text()}\n</script>"
        for n in SCRIPTS
    )


def robot_link_poses(plan: dict) -> tuple[list[str], np.ndarray, list[float], int | None, int] | None:
    """The Panda along the plan's trajectory: (link names, their base-frame poses per waypoint (T, L, 4, 4),
    the waypoint times (s), the waypoint from which the tool moves with the hand — the end of the ``grasp``
    segment, fingers at the grasp opening before it and closed to the tool's width after it — and the hand's
    index among the links). None without a trajectory."""
    traj = (plan or {}).get("trajectory")
    if not traj or not traj.get("positions"):
        return None
    kin = kinematics()
    q = np.asarray(traj["positions"], dtype=np.float64)
    seg = {s["name"]: (s["start"], s["end"]) for s in traj.get("segments", [])}
    attach = seg["grasp"][1] if "grasp" in seg else None
    grasp = plan.get("grasp") or {}
    opening = float(grasp.get("opening", 0.04))
    closed = float(grasp.get("width", 2 * opening)) / 2
    links = list(kin.meshes)
    poses = np.empty((len(q), len(links), 4, 4))
    for i, qi in enumerate(q):
        fk = kin.fk(qi[:7], opening if attach is None or i < attach else closed)
        poses[i] = [fk[n] for n in links]
    return links, poses, [float(t) for t in traj["times"]], attach, links.index("panda_hand")


def robot_frames(plan: dict) -> dict | None:
    """``robot_link_poses`` for the page: poses as base64 float32 (row-major), the links' STL meshes and
    origins. None without a trajectory."""
    got = robot_link_poses(plan)
    if got is None:
        return None
    _, poses, times, attach, hand = got
    kin = kinematics()
    return {
        "links": [
            {"name": n, "stl": base64.b64encode(p.read_bytes()).decode(), "origin": o.tolist()}
            for n, (p, o) in kin.meshes.items()
        ],
        "frames": _b64(poses.reshape(len(times), -1)),
        "n": len(times),
        "times": times,
        "attach": attach,
        "hand": hand,
    }


def viewer_scene(result: dict, get_bytes, get_arrays) -> dict:
    """The page's data from a job's ``result`` and its artifacts (``get_bytes(id) -> bytes``,
    ``get_arrays(id) -> dict``). Base frame throughout; the meshes are the camera-frame PLYs with
    ``T_world_camera`` applied on the page."""
    obs = result["observation"]
    T = obs.get("T_world_camera")
    T = np.eye(4) if T is None else np.asarray(T, dtype=np.float64)
    sel = result["selection"]
    meshes = []
    for role, m in result.get("meshes", {}).items():
        meshes.append(
            {
                "role": role,
                "name": m["object"],
                "ply": base64.b64encode(get_bytes(m["ply"])).decode(),
                "color": MESH_COLORS.get(role, (160, 160, 160)),
            }
        )
    regions, lows = [], []
    for key, r in result.get("regions", {}).items():
        a = get_arrays(r["artifacts"]["data"])
        p = a["points_world"] if "points_world" in a else transform_points(T, a["points"])
        lows.append(p)
        p = p[:: max(1, int(np.ceil(len(p) / MAX_REGION_POINTS)))]
        regions.append(
            {
                "key": key,
                "label": f"{key.replace('_', ' ')}: {r['object']} {r['part']}",
                "points": _b64(p),
                "color": REGION_COLORS.get(key, (200, 200, 200)),
            }
        )
    plan = result.get("plan") or {}
    table_z = float((plan.get("robot") or {}).get("table_z", 0.0))
    centre = np.concatenate(lows).mean(axis=0) if lows else T[:3, 3] + T[:3, 2] * 0.5
    poses = []
    if plan.get("grasp"):
        poses.append({"name": "grasp", "T": plan["grasp"]["T_world_ee"]})
    poses += [{"name": e["name"], "T": e["T_world_ee"]} for e in plan.get("ee_poses", [])]
    return {
        "title": result["instruction"],
        "selection": f"tool {sel['tool']} (grasp {sel['grasp_part']}, act {sel['function_part']}) → "
        f"target {sel['target']} ({sel['target_part']}), task {sel['task_type']}",
        "plan_status": plan_verdict(result.get("plan"), requested=False),
        "camera": {"T_world_camera": T.tolist(), **obs["intrinsics"]},
        "centre": centre.tolist(),
        # Without a camera pose the scene is drawn in the camera frame and there is no table to place.
        "table": None
        if obs.get("T_world_camera") is None
        else {"z": table_z, "x": [-0.25, 1.05], "y": [-0.65, 0.65]},
        "meshes": meshes,
        "regions": regions,
        "poses": poses,
        "robot": robot_frames(plan),
    }


def viewer_html(scene: dict) -> str:
    """The page: the vendored scripts, the scene as JSON and the viewer's own script."""
    data = json.dumps(scene).replace("</", "<\\/")
    return _PAGE.replace("__SCRIPTS__", _scripts()).replace("__DATA__", data)


def write_viewer(result: dict, artifacts, path: Path) -> None:
    """``view.html`` for a finished job whose artifacts are in ``artifacts`` (an ``ArtifactStore``)."""
    scene = viewer_scene(result, lambda i: artifacts.get(i)[0], artifacts.get_arrays)
    Path(path).write_text(viewer_html(scene))


_PAGE = r"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>GROW² job viewer</title>
<style>
html, body { margin: 0; height: 100%; overflow: hidden; background: #f4f4f2; font: 13px sans-serif; }
#panel { position: absolute; top: 8px; left: 8px; background: rgba(255,255,255,.85); padding: 6px 9px;
         border-radius: 4px; max-width: 40%; font-size: 12px; }
#panel .sw { display: inline-block; width: 11px; height: 11px; margin-right: 5px; vertical-align: -1px; }
#controls { position: absolute; bottom: 8px; left: 8px; right: 8px; display: flex; gap: 8px;
            align-items: center; background: rgba(255,255,255,.88); padding: 6px 10px; border-radius: 4px; }
#controls input[type=range] { flex: 1; }
</style></head>
<body data-ready="0" data-frame="-1" data-advanced="0" data-errors="">
<div id="panel"><b id="title"></b><div id="sel"></div><div id="plan"></div><div id="legend"></div>
<div style="color:#666">drag: rotate · right-drag: pan · wheel: zoom · space: play/pause · h: hide</div></div>
<div id="controls"><button id="play">pause</button><input id="time" type="range" min="0" max="0" value="0">
<span id="clock">0.00 s</span></div>
<script>
window.__errors = [];
function __err(msg) { window.__errors.push(String(msg)); document.body.dataset.errors = window.__errors.join(" | "); }
window.addEventListener("error", e => __err(e.message));
const __ce = console.error.bind(console);
console.error = (...a) => { __err(a.join(" ")); __ce(...a); };
</script>
__SCRIPTS__
<script>
const S = __DATA__;
const el = id => document.getElementById(id);
el("title").textContent = S.title;
el("sel").textContent = S.selection;
el("plan").textContent = "plan: " + S.plan_status;
const rgb = c => "rgb(" + c.join(",") + ")";
const legend = [];
S.meshes.forEach(m => legend.push([m.role + ": " + m.name, m.color]));
S.regions.forEach(r => legend.push([r.label, r.color]));
if (S.poses.length) legend.push(["grasp (black) and key poses (grey): gripper frames", [60, 60, 60]]);
if (S.robot) legend.push(["Franka Panda along the trajectory", [200, 200, 205]]);
el("legend").innerHTML = legend.map(([t, c]) =>
  '<div><span class="sw" style="background:' + rgb(c) + '"></span>' + t.replace(/</g, "&lt;") + "</div>").join("");

const b64 = s => Uint8Array.from(atob(s), ch => ch.charCodeAt(0)).buffer;
const floats = s => new Float32Array(b64(s));
const mat = rows => new THREE.Matrix4().set(...rows.flat());
const color = c => new THREE.Color(c[0] / 255, c[1] / 255, c[2] / 255);

const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
document.body.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f4f2);
scene.add(new THREE.AmbientLight(0xffffff, 0.55));
const sun = new THREE.DirectionalLight(0xffffff, 0.55);
sun.position.set(0.5, -0.8, 2.0);
scene.add(sun);

// The table top (z = table height) and the base frame's axes at the robot's base.
const t = S.table;
if (t) {
  const tableTop = new THREE.Mesh(new THREE.PlaneGeometry(t.x[1] - t.x[0], t.y[1] - t.y[0]),
    new THREE.MeshLambertMaterial({ color: 0xd9d6cf, side: THREE.DoubleSide }));
  tableTop.position.set((t.x[0] + t.x[1]) / 2, (t.y[0] + t.y[1]) / 2, t.z - 0.0005);
  scene.add(tableTop);
}
const axes = new THREE.AxesHelper(0.15);
scene.add(axes);

const Twc = mat(S.camera.T_world_camera);
const ply = new THREE.PLYLoader();
const meshes = {};
S.meshes.forEach(m => {
  const g = ply.parse(b64(m.ply));
  g.computeVertexNormals();
  const mesh = new THREE.Mesh(g, new THREE.MeshLambertMaterial({ color: color(m.color), side: THREE.DoubleSide }));
  mesh.matrixAutoUpdate = false;
  mesh.matrix.copy(Twc);
  meshes[m.role] = mesh;
  scene.add(mesh);
});
// The tool's regions move with the tool once it is grasped (toolRegions follows meshes.tool).
const toolRegions = new THREE.Group();
toolRegions.matrixAutoUpdate = false;
scene.add(toolRegions);
const TwcInv = new THREE.Matrix4().getInverse(Twc);
S.regions.forEach(r => {
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.BufferAttribute(floats(r.points), 3));
  const size = r.key === "tool_grasp" ? 0.0045 : 0.003;  // grasp drawn larger: visible where parts coincide
  const pts = new THREE.Points(g, new THREE.PointsMaterial({ color: color(r.color), size: size }));
  (r.key.startsWith("tool_") ? toolRegions : scene).add(pts);
});

// A gripper frame: palm bar, two fingers along the hand's z, and the approach axis.
function gripper(T, col) {
  const g = new THREE.Group();
  const m = new THREE.LineBasicMaterial({ color: col });
  const seg = (a, b) => { const q = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(...a), new THREE.Vector3(...b)]);
                          g.add(new THREE.Line(q, m)); };
  seg([0, -0.04, 0.058], [0, 0.04, 0.058]); seg([0, -0.04, 0.058], [0, -0.04, 0.105]);
  seg([0, 0.04, 0.058], [0, 0.04, 0.105]); seg([0, 0, 0], [0, 0, 0.058]);
  g.matrixAutoUpdate = false; g.matrix.copy(mat(T));
  return g;
}
S.poses.forEach((p, i) => scene.add(gripper(p.T, i === 0 ? 0x101010 : 0x606060)));

// The Panda: one mesh per link, posed per waypoint; the tool follows the hand after the grasp.
const R = S.robot;
let frames = null, links = [], toolFromHand = null;
if (R) {
  frames = floats(R.frames);
  const stl = new THREE.STLLoader();
  const mat0 = new THREE.MeshLambertMaterial({ color: 0xc8c8cd });
  links = R.links.map(l => {
    const g = stl.parse(b64(l.stl));
    g.applyMatrix(mat(l.origin));
    const m = new THREE.Mesh(g, mat0);
    m.matrixAutoUpdate = false;
    scene.add(m);
    return m;
  });
  el("time").max = String(R.n - 1);
}
const L = R ? R.links.length : 0;
const linkPose = (i, k) => { const o = (i * L + k) * 16; return new THREE.Matrix4().set(...frames.slice(o, o + 16)); };
function showFrame(i) {
  if (!R) return;
  i = Math.max(0, Math.min(R.n - 1, i));
  for (let k = 0; k < L; k++) links[k].matrix.copy(linkPose(i, k));
  if (meshes.tool && R.attach !== null) {
    if (toolFromHand === null) toolFromHand = new THREE.Matrix4().getInverse(linkPose(R.attach - 1, R.hand)).multiply(Twc);
    meshes.tool.matrix.copy(i >= R.attach ? linkPose(i, R.hand).multiply(toolFromHand) : Twc);
    toolRegions.matrix.multiplyMatrices(meshes.tool.matrix, TwcInv);
  }
  el("time").value = String(i);
  el("clock").textContent = R.times[i].toFixed(2) + " s";
  if (document.body.dataset.frame !== String(i)) document.body.dataset.advanced = String(++advanced);
  document.body.dataset.frame = String(i);
}
let advanced = 0;

// The first view: the observing camera (OpenCV pose and intrinsics); orbit about the scene, z up.
const C = S.camera;
const camera = new THREE.PerspectiveCamera(50, C.width / C.height, 0.01, 20);
const eye = new THREE.Vector3().setFromMatrixPosition(Twc);
const fwd = new THREE.Vector3(C.T_world_camera[0][2], C.T_world_camera[1][2], C.T_world_camera[2][2]);
const centre = new THREE.Vector3(...S.centre);
camera.position.copy(eye);
camera.up.set(0, 0, 1);
const controls = new THREE.OrbitControls(camera, renderer.domElement);
controls.target.copy(eye.clone().add(fwd.clone().multiplyScalar(Math.max(0.1, centre.clone().sub(eye).dot(fwd)))));
controls.screenSpacePanning = true;
controls.minDistance = 0.05; controls.maxDistance = 6;
function project() {
  // The camera's intrinsics as an OpenGL projection (pixel origin top-left, principal point honoured).
  const n = camera.near, f = camera.far, W = C.width, H = C.height;
  camera.projectionMatrix.set(2 * C.fx / W, 0, 1 - 2 * C.cx / W, 0,
                              0, 2 * C.fy / H, 2 * C.cy / H - 1, 0,
                              0, 0, -(f + n) / (f - n), -2 * f * n / (f - n),
                              0, 0, -1, 0);
  camera.projectionMatrixInverse.getInverse(camera.projectionMatrix);
}
function resize() {
  const s = Math.min(window.innerWidth / C.width, window.innerHeight / C.height);
  renderer.setSize(Math.round(C.width * s), Math.round(C.height * s));
  project();
}
window.addEventListener("resize", resize);
resize();
controls.update();

// view.html#frame=K opens paused at waypoint K (a link to one moment of the plan); #panel=0 hides the legend
// (h toggles it).
if (/panel=0/.test(window.location.hash)) el("panel").style.display = "none";
window.addEventListener("keydown", e => {
  if (e.key === "h") el("panel").style.display = el("panel").style.display === "none" ? "" : "none";
});
const fromHash = /frame=(\d+)/.exec(window.location.hash);
let playing = !!R && !fromHash, t0 = null, frame = fromHash ? Number(fromHash[1]) : 0;
el("play").textContent = R ? (playing ? "pause" : "play") : "no trajectory";
el("play").disabled = !R;
el("play").onclick = () => { playing = !playing; t0 = null; el("play").textContent = playing ? "pause" : "play"; };
window.addEventListener("keydown", e => { if (e.code === "Space") el("play").onclick(); });
el("time").oninput = () => { frame = Number(el("time").value); playing = false; el("play").textContent = "play"; showFrame(frame); };
function tick(now) {
  if (playing && R) {
    if (t0 === null) t0 = now - 1000 * R.times[frame];
    const t = ((now - t0) / 1000) % (R.times[R.n - 1] + 1.0);  // a second's rest at the end
    let i = frame; while (i + 1 < R.n && R.times[i + 1] <= t) i++;
    if (t < R.times[frame]) i = 0;
    frame = i;
    showFrame(frame);
  }
  controls.update();
  renderer.render(scene, camera);
  requestAnimationFrame(tick);
}
showFrame(frame);
renderer.render(scene, camera);
document.body.dataset.ready = "1";
requestAnimationFrame(tick);
</script></body></html>
"""
