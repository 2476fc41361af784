import json

from PIL import Image
from typer.testing import CliRunner

from services.cli import app

runner = CliRunner()


def test_sample_then_show(tmp_path):
    out = tmp_path / "scene"
    r = runner.invoke(app, ["scene", "sample", "--task", "cut", "--seed", "3", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert (out / "scene.json").is_file() and (out / "rgb.png").is_file()
    r = runner.invoke(app, ["scene", "show", str(out)])
    assert r.exit_code == 0, r.output
    png = Image.open(out / "overview.png")
    assert png.size[0] > 800 and png.size[1] > 600


def _fails_cleanly(args, out, needle):
    r = runner.invoke(app, args)
    assert r.exit_code != 0
    assert needle in r.output
    assert not out.exists()
    assert not any(p.name.startswith(f".{out.name}.") for p in out.parent.iterdir()), "partial folder left"


def test_bad_input_gives_a_message_and_no_folder(tmp_path):
    out = tmp_path / "x"
    _fails_cleanly(["scene", "sample", "--task", "juggle", "--out", str(out)], out, "unknown task")
    _fails_cleanly(
        ["scene", "sample", "--task", "cut", "--distractors", "40", "--out", str(out)], out, "error:"
    )
    bad = json.dumps({"fx": 0, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480})
    _fails_cleanly(
        ["scene", "sample", "--task", "cut", "--intrinsics", bad, "--out", str(out)],
        out,
        "invalid intrinsics",
    )
    _fails_cleanly(
        ["scene", "sample", "--task", "cut", "--intrinsics", "{not json", "--out", str(out)],
        out,
        "invalid intrinsics",
    )


def test_existing_folder_is_not_overwritten_without_flag(tmp_path):
    out = tmp_path / "keep"
    out.mkdir()
    (out / "mine.txt").write_text("precious")
    r = runner.invoke(app, ["scene", "sample", "--task", "cut", "--out", str(out)])
    assert r.exit_code != 0 and "already exists" in r.output
    assert (out / "mine.txt").read_text() == "precious"


def test_show_on_a_non_scene_folder_fails(tmp_path):
    r = runner.invoke(app, ["scene", "show", str(tmp_path)])
    assert r.exit_code != 0 and "not a scene folder" in r.output


def test_ground_own_image_with_an_objects_file(tmp_path, scene_dir):
    """``grow2 ground`` with RGB-D files, the scene kit's camera_pose.json and an objects file of mask PNGs."""
    import numpy as np

    instance = np.asarray(Image.open(scene_dir / "instance.png"))
    objects = []
    for o in json.loads((scene_dir / "scene.json").read_text())["objects"]:
        m = instance == o["instance_id"]
        if m.any():
            Image.fromarray(m.astype(np.uint8) * 255).save(tmp_path / f"{o['instance_id']}.png")
            objects.append({"name": o["name"], "mask": f"{o['instance_id']}.png"})
    (tmp_path / "objects.json").write_text(json.dumps(objects))
    base = ["ground", "--rgb", str(scene_dir / "rgb.png"), "--depth", str(scene_dir / "depth.png")]
    base += [
        "--intrinsics",
        str(scene_dir / "intrinsics.json"),
        "--pose",
        str(scene_dir / "camera_pose.json"),
    ]
    base += ["--instruction", "cut the cake", "--no-plan", "--views", "4"]
    out = tmp_path / "result.json"
    r = runner.invoke(app, [*base, "--objects", str(tmp_path / "objects.json"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "plan not requested" in r.output and "none" not in r.output.split("plan")[-1]
    result = json.loads(out.read_text())["result"]
    assert result["backends"]["objects"] == "client" and set(result["regions"]) == {
        "tool_grasp",
        "tool_function",
        "target_function",
    }
    objects[0]["mask"] = "missing.png"
    (tmp_path / "objects.json").write_text(json.dumps(objects))
    r = runner.invoke(app, [*base, "--objects", str(tmp_path / "objects.json")])
    assert r.exit_code != 0 and "no such file" in r.output and "Traceback" not in r.output


def test_ground_refuses_a_robot_state_outside_the_joint_limits_in_one_line(tmp_path):
    bad = json.dumps({"joints": [0, 0, 0, 0.5, 0, 1, 0]})
    r = runner.invoke(app, ["ground", "--task", "cut", "--robot", bad, "--out", str(tmp_path / "r.json")])
    assert r.exit_code != 0 and "panda_joint4" in r.output and "Traceback" not in r.output, r.output
    r = runner.invoke(
        app, ["ground", "--task", "cut", "--robot", "{not json", "--out", str(tmp_path / "r.json")]
    )
    assert r.exit_code != 0 and "invalid robot" in r.output


def test_ground_writes_the_viewer_page_and_a_rerun_recording(tmp_path):
    out, view, rrd = tmp_path / "r.json", tmp_path / "view.html", tmp_path / "job.rrd"
    args = ["ground", "--task", "lift", "--seed", "1", "--views", "2", "--no-plan", "--out", str(out)]
    r = runner.invoke(app, [*args, "--view", str(view), "--rerun", str(rrd)])
    assert r.exit_code == 0, r.output
    assert "GROW² job viewer" in view.read_text() and rrd.read_bytes()[:4] == b"RRF2"
