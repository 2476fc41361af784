"""Figures of a grounding result: an overlay PNG and a self-contained HTML 3D view of regions and key poses."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from services.common.camera import project

COLORS = {"tool_grasp": (40, 200, 80), "tool_function": (230, 60, 50), "target_function": (50, 120, 240)}


def overlay_png(result: dict, path: Path) -> None:
    """RGB with the selected tool (orange) and target (cyan) masks and the three regions' points projected."""
    a = result["_arrays"]
    img = a["rgb"].astype(np.float64)
    for oid, col in ((a["tool_id"], (255, 160, 0)), (a["target_id"], (0, 220, 220))):
        m = a["masks"][oid]
        img[m] = 0.55 * img[m] + 0.45 * np.array(col)
    out = Image.fromarray(np.clip(img, 0, 255).astype(np.uint8))
    draw = ImageDraw.Draw(out)
    K = a["K"]
    for key, region in a["regions"].items():
        uv = project(K, region.points[:: max(1, len(region.points) // 1500)])
        for u, v in uv:
            draw.point((float(u), float(v)), fill=COLORS[key])
    sel = result["selection"]
    draw.rectangle((0, 0, out.width, 16), fill=(0, 0, 0))
    draw.text(
        (4, 2),
        f"{result['instruction']} -> tool {sel['tool']} (grasp {sel['grasp_part']}, act "
        f"{sel['function_part']}), target {sel['target']} ({sel['target_part']})",
        fill=(255, 255, 255),
    )
    out.save(path)


_HTML = """<!doctype html><html><head><meta charset="utf-8"><title>GROW² result</title>
<style>body{margin:0;font:13px sans-serif;background:#111;color:#ddd}#c{display:block}#l{position:absolute;top:8px;left:8px}</style>
</head><body><div id="l"></div><canvas id="c"></canvas><script>
const D = __DATA__;
const c = document.getElementById('c'), g = c.getContext('2d');
document.getElementById('l').innerHTML = D.title + '<br>' + D.legend.map(x => `<span style="color:${x[1]}">■</span> ${x[0]}`).join('<br>') + '<br>drag to rotate, wheel to zoom';
let yaw = 0.6, pitch = 0.5, zoom = 1, drag = null;
function resize(){ c.width = innerWidth; c.height = innerHeight; draw(); }
function draw(){
  g.fillStyle = '#111'; g.fillRect(0, 0, c.width, c.height);
  const s = Math.min(c.width, c.height) * 1.4 * zoom, cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
  const pts = [];
  for (const set of D.sets) for (const p of set.p) {
    const x = p[0] - D.center[0], y = p[1] - D.center[1], z = p[2] - D.center[2];
    const X = cy * x - sy * y, Y = sy * x + cy * y, Zs = cp * z - sp * Y, depth = sp * z + cp * Y;
    pts.push([c.width / 2 + s * X, c.height / 2 - s * Zs, depth, set.c, set.r]);
  }
  pts.sort((a, b) => b[2] - a[2]);
  for (const p of pts) { g.fillStyle = p[3]; g.fillRect(p[0], p[1], p[4], p[4]); }
}
c.onmousedown = e => drag = [e.clientX, e.clientY]; onmouseup = () => drag = null;
onmousemove = e => { if (!drag) return; yaw += (e.clientX - drag[0]) * 0.01; pitch += (e.clientY - drag[1]) * 0.01; drag = [e.clientX, e.clientY]; draw(); };
c.onwheel = e => { zoom *= e.deltaY < 0 ? 1.1 : 0.9; draw(); e.preventDefault(); };
onresize = resize; resize();
</script></body></html>"""


def html_view(result: dict, path: Path) -> None:
    """Self-contained HTML (no network): region points in world, key-pose tool positions as markers."""
    a = result["_arrays"]
    sets, legend = [], []
    for key, region in a["regions"].items():
        pts = region.points_world[:: max(1, len(region.points_world) // 3000)]
        col = "rgb({},{},{})".format(*COLORS[key])
        sets.append({"p": np.round(pts, 4).tolist(), "c": col, "r": 2})
        legend.append([key.replace("_", " "), col])
    plan = result.get("plan") or {}
    for kp in plan.get("ee_poses", []):
        T = np.array(kp["T_world_ee"])
        tcp = T[:3, :3] @ [0, 0, 0.105] + T[:3, 3]
        sets.append({"p": [np.round(tcp, 4).tolist()], "c": "#ffd400", "r": 7})
    if plan.get("ee_poses"):
        legend.append(["key poses (grasp point)", "#ffd400"])
    allp = np.concatenate([np.array(s["p"]) for s in sets]) if sets else np.zeros((1, 3))
    data = {"sets": sets, "legend": legend, "center": allp.mean(0).tolist(), "title": result["instruction"]}
    path.write_text(_HTML.replace("__DATA__", json.dumps(data)))


def arrays_from_artifacts(result: dict, artifacts) -> dict:
    """What the figures need (``result["_arrays"]``), read back from a finished job's artifacts."""
    from types import SimpleNamespace

    from services.common.camera import Intrinsics
    from services.common.observation import rle_decode

    obs = result["observation"]
    sel = result["selection"]
    regions = {}
    for key, r in result["regions"].items():
        a = artifacts.get_arrays(r["artifacts"]["data"])
        regions[key] = SimpleNamespace(points=a["points"], points_world=a.get("points_world", a["points"]))
    return {
        "rgb": artifacts.get_arrays(obs["arrays"])["rgb"],
        "masks": {n: rle_decode(o["rle"]) for n, o in result["objects"].items() if o.get("rle")},
        "tool_id": sel["tool"],
        "target_id": sel["target"],
        "regions": regions,
        "K": Intrinsics(**obs["intrinsics"]),
    }
