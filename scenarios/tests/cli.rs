//! The `stovsg` binary: render output layout, the benchmark's JSON, and clear errors on bad input.

use std::path::{Path, PathBuf};
use std::process::Command;

use stovsg_perception::recording::{RecordingManifest, decode_npy_u32};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn stovsg(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stovsg"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run stovsg")
}

fn png_info(path: &Path) -> (u32, u32, png::ColorType, png::BitDepth) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let reader = dec.read_info().unwrap();
    let i = reader.info();
    (i.width, i.height, i.color_type, i.bit_depth)
}

#[test]
fn render_writes_the_documented_layout() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec");
    let o = stovsg(&[
        "render",
        "--scene",
        "assets/scenes/tabletop.toml",
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "3",
        "--width",
        "848",
        "--height",
        "480",
        "--noise",
        "off",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: RecordingManifest =
        serde_json::from_str(&std::fs::read_to_string(out.join("camera.json")).unwrap()).unwrap();
    assert_eq!(m.frames.len(), 3);
    assert_eq!((m.intrinsics.width, m.intrinsics.height), (848, 480));
    assert!((m.frames[2].capture_time - 2.0 / 30.0).abs() < 1e-9);
    assert!(!m.noise);
    assert_eq!(
        png_info(&out.join("color_000002.png")),
        (848, 480, png::ColorType::Rgb, png::BitDepth::Eight)
    );
    assert_eq!(
        png_info(&out.join("depth_000002.png")),
        (848, 480, png::ColorType::Grayscale, png::BitDepth::Sixteen)
    );
    let (ids, w, h) = decode_npy_u32(&std::fs::read(out.join("ids_000002.npy")).unwrap()).unwrap();
    assert_eq!((w, h), (848, 480));
    let inst: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(out.join("instances.json")).unwrap())
            .unwrap();
    // Table, 20 objects, and the xArm's 10 bodies (base, 6 links, gripper body, 2 fingers).
    assert_eq!(inst.len(), 31);
    assert_eq!(inst[0]["label"], "table");
    assert!(inst.iter().any(|i| i["label"] == "robot arm"));
    assert!(inst.iter().any(|i| i["label"] == "gripper"));
    // Every id in the image is a listed instance, and the table is in view.
    let max = inst.len() as u32;
    assert!(ids.iter().all(|i| *i <= max));
    assert!(ids.contains(&1));
}

#[test]
fn bench_render_json_has_the_three_sizes_and_the_adapter() {
    let o = stovsg(&["bench", "render", "--frames", "3", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let sizes: Vec<(u64, u64)> = v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["width"].as_u64().unwrap(), r["height"].as_u64().unwrap()))
        .collect();
    assert_eq!(sizes, [(640, 480), (848, 480), (1280, 720)]);
    assert!(v["results"][0]["fps"].as_f64().unwrap() > 0.0);
    assert!(!v["adapter"]["name"].as_str().unwrap().is_empty());
    assert!(!v["adapter"]["backend"].as_str().unwrap().is_empty());
}

/// Writes a library and a scene into a temp folder, each with one text replacement applied.
fn bad_setup(lib_edit: (&str, &str), scene_edit: (&str, &str)) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let lib = r#"
[[object]]
name = "cube"
label = "block"
shape = { type = "box", size = [0.05, 0.05, 0.05] }
mass = 0.1
colour = [0.5, 0.5, 0.5]
"#
    .replacen(lib_edit.0, lib_edit.1, 1);
    std::fs::write(dir.path().join("lib.toml"), lib).unwrap();
    let scene = r#"
[scene]
name = "bad"
libraries = ["lib.toml"]
[table]
size = [1.0, 1.0, 0.04]
[camera]
position = [1.0, 0.0, 0.5]
look_at = [0.0, 0.0, 0.0]
[[object]]
name = "c1"
kind = "cube"
position = [0.0, 0.0]
"#
    .replacen(scene_edit.0, scene_edit.1, 1);
    let p = dir.path().join("scene.toml");
    std::fs::write(&p, scene).unwrap();
    (dir, p)
}

#[test]
fn bad_scene_files_give_an_error_naming_the_file_and_field() {
    let shape = "type = \"box\", size = [0.05, 0.05, 0.05]";
    let cases = [
        (
            (shape, "type = \"cone\", radius = 0.05"),
            ("", ""),
            "lib.toml",
            "cone",
        ),
        (("mass = 0.1\n", ""), ("", ""), "lib.toml", "mass"),
        (
            ("size = [0.05, 0.05, 0.05]", "size = [0.05, -0.05, 0.05]"),
            ("", ""),
            "lib.toml",
            "object[0].shape.size[1]",
        ),
        (
            (shape, "type = \"mesh\", path = \"meshes/gone.stl\""),
            ("", ""),
            "lib.toml",
            "object[0].shape.path",
        ),
        (
            ("", ""),
            ("size = [1.0, 1.0, 0.04]", "size = [1.0, 0.0, 0.04]"),
            "scene.toml",
            "table.size[1]",
        ),
        (
            ("", ""),
            ("look_at = [0.0, 0.0, 0.0]\n", ""),
            "scene.toml",
            "camera.look_at",
        ),
        (
            ("", ""),
            ("kind = \"cube\"", "kind = \"sphere\""),
            "scene.toml",
            "object[0].kind",
        ),
    ];
    for (lib_edit, scene_edit, file, field) in cases {
        let (dir, scene) = bad_setup(lib_edit, scene_edit);
        let out = dir.path().join("o");
        let o = stovsg(&[
            "render",
            "--scene",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--frames",
            "1",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "accepted a bad file ({field})");
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains(file) && err.contains(field),
            "expected {file} and `{field}` in: {err}"
        );
    }
    let o = stovsg(&["render", "--scene", "does/not/exist.toml", "--frames", "1"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("does/not/exist.toml") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn without_an_adapter_the_error_names_the_packages_to_install() {
    // Metal is not compiled in on Linux: asking only for it leaves wgpu without any adapter.
    let o = Command::new(env!("CARGO_BIN_EXE_stovsg"))
        .args(["render", "--frames", "1", "--out"])
        .arg(tempfile::tempdir().unwrap().path())
        .env("WGPU_BACKEND", "metal")
        .current_dir(root())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("mesa-vulkan-drivers") && err.contains("libegl-mesa0"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn robot_fk_and_ik_round_trip_on_the_command_line() {
    let q = ["0.3", "-0.5", "-0.9", "0.2", "1.3", "-0.4"];
    let mut args = vec!["robot", "fk"];
    args.extend(q);
    args.push("--json");
    let o = stovsg(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["tool"]["link"], "link6");
    assert_eq!(v["links"].as_array().unwrap().len(), 11);
    let p: Vec<f64> = serde_json::from_value(v["tool"]["position"].clone()).unwrap();
    let r: Vec<f64> = serde_json::from_value(v["tool"]["quaternion_xyzw"].clone()).unwrap();
    let pose: Vec<String> = p.iter().chain(&r).map(|x| x.to_string()).collect();
    let mut args: Vec<&str> = vec!["robot", "ik"];
    args.extend(pose.iter().map(String::as_str));
    args.extend([
        "--seed", "0.25", "-0.45", "-0.95", "0.25", "1.25", "-0.35", "--json",
    ]);
    let o = stovsg(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let sol: Vec<f64> = serde_json::from_value(v["joints"].clone()).unwrap();
    for (a, b) in sol.iter().zip(q) {
        assert!((a - b.parse::<f64>().unwrap()).abs() < 1e-3, "{sol:?}");
    }
}

#[test]
fn robot_commands_reject_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.urdf");
    std::fs::write(&bad, "<robot name=\"x\"><link name=\"a\"></robot>").unwrap();
    let nomesh = dir.path().join("nomesh.urdf");
    let text = std::fs::read_to_string(root().join("assets/robots/xarm6/xarm6.urdf"))
        .unwrap()
        .replacen(
            "<geometry><cylinder radius=\"0.065\" length=\"0.2\"/></geometry>",
            "<geometry><mesh filename=\"package://xarm_description/meshes/base.stl\"/></geometry>",
            1,
        );
    std::fs::write(&nomesh, text).unwrap();
    let words = |s: String| -> Vec<String> { s.split_whitespace().map(str::to_string).collect() };
    let cases = [
        (
            words(format!("robot fk 0 0 0 0 0 0 --urdf {}", bad.display())),
            "malformed URDF",
        ),
        (
            words(format!("robot fk 0 0 0 0 0 0 --urdf {}", nomesh.display())),
            "base.stl",
        ),
        (words("robot fk 0 0 0.5 0 0 0".into()), "joint3"),
        (words("robot ik 1.5 0 0.2 1 0 0 0".into()), "out of reach"),
        (words("robot ik 0.3 0 0.2 2 0 0 0".into()), "quaternion"),
    ];
    for (args, needle) in cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = stovsg(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "accepted {args:?}");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "expected `{needle}` in: {err}"
        );
    }
}

#[test]
fn graph_build_eval_and_query_on_a_rendered_recording() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let o = stovsg(&[
        "render",
        "--scene",
        "assets/scenes/tabletop_dynamic.toml",
        "--out",
        rec.to_str().unwrap(),
        "--frames",
        "40",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(rec.join("truth.json").is_file());
    let graph = dir.path().join("graph.json");
    let o = stovsg(&[
        "graph",
        "build",
        "--frames",
        rec.to_str().unwrap(),
        "--out",
        graph.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = stovsg(&["graph", "eval", "--frames", rec.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "node_accuracy",
        "object_recall",
        "spatial_accuracy",
        "temporal_accuracy",
    ] {
        assert!(
            v[k]["value"].is_number() && v[k]["total"].as_u64().unwrap() > 0,
            "{k} missing: {v}"
        );
    }
    for k in ["id_switches", "fragmentations"] {
        assert!(v[k].is_number(), "{k} missing: {v}");
    }
    assert!(v["node_accuracy"]["value"].as_f64().unwrap() >= 0.9, "{v}");
    let o = stovsg(&[
        "graph",
        "query",
        "--graph",
        graph.to_str().unwrap(),
        "--command",
        "grasp the orange",
        "--issued-at",
        "1.0",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["schema"], "stovsg-subgraph/2");
    assert_eq!(s["nodes"][0]["class"], "orange");
    assert_eq!(s["alignment"]["frame"], 30);
    // The same subgraph planned on by the subgraph planner, from a saved graph.
    let o = stovsg(&[
        "plan",
        "--graph",
        graph.to_str().unwrap(),
        "--command",
        "pick up the orange and put it in the bowl",
        "--issued-at",
        "1.0",
        "--planner",
        "subgraph",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(p["planner"], "subgraph");
    assert_eq!(p["actions"][0]["action"], "pick");
    // A plan from the saved graph: both modes agree on a static target; it validates.
    let o = stovsg(&[
        "plan",
        "--graph",
        graph.to_str().unwrap(),
        "--command",
        "pick up the orange and put it in the bowl",
        "--issued-at",
        "1.0",
        "--received-at",
        "1.2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(p["schema"], "stovsg-plan/1");
    assert_eq!(p["actions"][0]["action"], "pick");
    assert_eq!(p["actions"][1]["destination"]["relation"], "in");
    let o = stovsg(&[
        "plan",
        "--graph",
        graph.to_str().unwrap(),
        "--command",
        "pick up the giraffe",
        "--issued-at",
        "1.0",
    ]);
    // Nothing matches: the planner abstains (a valid answer, printed as JSON), it does not fail.
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(a["abstain"]["reason"], "not_found", "{a}");
    assert!(
        a["abstain"]["detail"].as_str().unwrap().contains("giraffe"),
        "{a}"
    );
    // A damaged recording: a missing frame is reported and counted, not fatal; a missing
    // manifest is an error naming it.
    std::fs::remove_file(rec.join("color_000005.png")).unwrap();
    let o = stovsg(&[
        "graph",
        "build",
        "--frames",
        rec.to_str().unwrap(),
        "--out",
        graph.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && out.contains("1 unreadable") && err.contains("color_000005.png"),
        "{out} {err}"
    );
    std::fs::remove_file(rec.join("camera.json")).unwrap();
    let o = stovsg(&["graph", "eval", "--frames", rec.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("camera.json") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn graph_eval_of_a_recording_with_nothing_to_track_reports_no_accuracy_and_fails() {
    // An empty table: the detector finds nothing, so there is no track or edge to score.
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let scene = dir.path().join("empty.toml");
    std::fs::write(
        &scene,
        format!(
            "[scene]\nname = \"empty\"\nseed = 1\nlibraries = [\"{}\"]\n\n[table]\nsize = [1.2, 1.2, 0.04]\ncentre = [0.45, 0.0]\n\n[camera]\nresolution = \"640x480\"\nposition = [1.55, 0.35, 1.0]\nlook_at = [0.36, 0.0, 0.2]\n",
            root.join("assets/objects/everyday.toml").display()
        ),
    )
    .unwrap();
    let rec = dir.path().join("rec");
    let o = stovsg(&[
        "render",
        "--scene",
        scene.to_str().unwrap(),
        "--out",
        rec.to_str().unwrap(),
        "--frames",
        "5",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = stovsg(&["graph", "eval", "--frames", rec.to_str().unwrap(), "--json"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "an empty graph must not pass: {err}");
    assert!(err.contains("nothing could be scored"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["node_accuracy"]["value"].is_null(), "{v}");
    assert_eq!(v["node_accuracy"]["reason"], "no tracks to score", "{v}");
}

#[test]
fn run_with_the_xarm_backend_executes_the_plan_through_the_emulator() {
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().unwrap();
    let o = stovsg(&[
        "generate",
        "--family",
        "control",
        "--count",
        "1",
        "--seed",
        "3",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let scenario = String::from_utf8_lossy(&o.stdout).trim().to_string();
    // The emulator in front of the same scenario's scene, on free ports.
    let mut em = Command::new(env!("CARGO_BIN_EXE_stovsg"))
        .args([
            "emulator",
            "--port",
            "0",
            "--report-port",
            "0",
            "--time-scale",
            "4",
            "--duration",
            "120",
            "--scenario",
            &scenario,
        ])
        .current_dir(root())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(em.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    // "xArm emulator: commands on 127.0.0.1:P, Rich reports on 127.0.0.1:R (...)"
    let port_after = |key: &str| -> String {
        let rest = &line[line.find(key).unwrap() + key.len()..];
        rest.split(|c: char| !c.is_ascii_digit() && c != '.' && c != ':')
            .next()
            .unwrap()
            .rsplit(':')
            .next()
            .unwrap()
            .to_string()
    };
    let (p, r) = (port_after("commands on "), port_after("reports on "));
    let o = stovsg(&[
        "--text-encoder",
        "lexical",
        "run",
        &scenario,
        "--backend",
        "xarm",
        "--xarm-host",
        "127.0.0.1",
        "--xarm-port",
        &p,
        "--xarm-report-port",
        &r,
    ]);
    let _ = em.kill();
    let _ = em.wait();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        out.contains("xArm at 127.0.0.1: the plan ran to its end"),
        "{out}"
    );
    // Without a host, or with an unknown backend: a clear error before anything runs.
    let o = stovsg(&["run", &scenario, "--backend", "xarm"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("--backend xarm needs --xarm-host"));
    // (The backend is a typed option: the parser names the bad value and the ones there are.)
    let o = stovsg(&["run", &scenario, "--backend", "ur5"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("'ur5'")
            && err.contains("--backend")
            && err.contains("[possible values: sim, xarm]"),
        "{err}"
    );
}

#[test]
fn an_installed_binary_finds_its_built_in_assets_from_any_directory() {
    // The binary copied out of the build tree (as `cargo install` does) and run from an empty
    // folder with no STOVSG_ASSETS: the built-in suite, scenes, library and URDF come from the
    // copy embedded in it.
    let dir = tempfile::tempdir().unwrap();
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    let exe = bin.join("stovsg");
    std::fs::copy(env!("CARGO_BIN_EXE_stovsg"), &exe).unwrap();
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();
    let run = |args: &[&str]| {
        Command::new(&exe)
            .args(args)
            .current_dir(&work)
            .env_remove("STOVSG_ASSETS")
            .env("XDG_CACHE_HOME", dir.path().join("cache"))
            .output()
            .expect("run the copied stovsg")
    };
    let o = run(&[
        "sweep",
        "--suite",
        "smoke",
        "--planners",
        "grounded",
        "--latencies",
        "0.5",
        "--seeds",
        "1",
        "--text-encoder",
        "lexical",
        "--out",
        "s",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(summary["episodes"].as_u64().unwrap() >= 10, "{summary}");
    assert_eq!(
        summary["planners"]["grounded"]["episodes"],
        summary["episodes"]
    );
    assert!(work.join("s/episodes.jsonl").is_file());
    // The unpacked assets are the repository's, byte for byte.
    let cache = std::fs::read_dir(dir.path().join("cache/stovsg"))
        .unwrap()
        .filter_map(|e| e.ok())
        .find(|e| e.file_name().to_string_lossy().starts_with("assets-"))
        .expect("an unpacked assets folder")
        .path();
    for f in [
        "scenarios/ci.toml",
        "scenes/workcell.toml",
        "robots/xarm6/xarm6.urdf",
    ] {
        assert_eq!(
            std::fs::read(cache.join(f)).unwrap(),
            std::fs::read(root().join("assets").join(f)).unwrap(),
            "{f}"
        );
    }
    // Other commands' defaults come from there too; --assets and STOVSG_ASSETS override it.
    let o = run(&["robot", "fk", "0", "0", "0", "0", "0", "0", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run(&[
        "--assets", "nowhere", "sweep", "--suite", "ci", "--out", "x",
    ]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--assets: nowhere is not a folder"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // Every suite the help names exists.
    let o = run(&["sweep", "--help"]);
    let help = String::from_utf8_lossy(&o.stdout).to_string();
    for name in ["ci", "smoke"] {
        assert!(help.contains(&format!("`{name}`")), "{help}");
        assert!(
            root()
                .join(format!("assets/scenarios/{name}.toml"))
                .is_file()
        );
    }
    assert!(!help.contains("paper"), "{help}");
}

/// A sweep killed with SIGKILL part-way and resumed gives the episodes an uninterrupted one does,
/// byte for byte; a last line cut short is run again; another sweep's folder is refused.
#[test]
fn a_killed_sweep_resumes_to_the_uninterrupted_result() {
    let dir = tempfile::tempdir().unwrap();
    // The generator finds its scenes beside the suite's folder, as in `assets/`.
    std::fs::create_dir(dir.path().join("scenarios")).unwrap();
    std::os::unix::fs::symlink(root().join("assets/scenes"), dir.path().join("scenes")).unwrap();
    let suite = dir.path().join("scenarios/suite.toml");
    std::fs::write(
        &suite,
        "[suite]\nname = \"resume\"\nplanners = [\"grounded\"]\nseed = 3\n\n\
         [[generate]]\nfamily = \"control\"\nvariants = 6\nlatencies = [0.0]\n",
    )
    .unwrap();
    let sweep = |out: &Path| -> Vec<String> {
        [
            "--text-encoder",
            "lexical",
            "sweep",
            "--suite",
            suite.to_str().unwrap(),
            "--jobs",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    let whole = dir.path().join("whole");
    let o = stovsg(&sweep(&whole).iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let cut = dir.path().join("cut");
    let mut child = Command::new(env!("CARGO_BIN_EXE_stovsg"))
        .args(sweep(&cut))
        .current_dir(root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let journal = cut.join("episodes.jsonl");
    let t0 = std::time::Instant::now();
    loop {
        let lines = std::fs::read_to_string(&journal)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines >= 2 {
            break;
        }
        assert!(t0.elapsed().as_secs() < 300, "the sweep wrote no records");
        assert!(
            child.try_wait().unwrap().is_none(),
            "the sweep ended before the kill"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let before = std::fs::read_to_string(&journal).unwrap();
    let kept = before.lines().filter(|l| l.ends_with('}')).count();
    assert!(
        (2..6).contains(&kept),
        "{kept} episodes recorded before the kill"
    );
    // As if the kill had cut the next record mid-write.
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(&journal)
        .unwrap();
    use std::io::Write;
    f.write_all(b"{\"index\":5,\"config\":{\"scen").unwrap();
    drop(f);

    let o = stovsg(&[
        "--text-encoder",
        "lexical",
        "sweep",
        "--resume",
        cut.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains(&format!("{kept} episodes recorded, the rest run now")),
        "{out}"
    );
    let sorted = |p: &Path| {
        let mut l: Vec<String> = std::fs::read_to_string(p.join("episodes.jsonl"))
            .unwrap()
            .lines()
            .map(String::from)
            .collect();
        l.sort();
        l
    };
    let (a, b) = (sorted(&whole), sorted(&cut));
    assert_eq!(a.len(), 6);
    let keys = |l: &[String]| -> Vec<String> { l.iter().map(|x| x[..20].to_string()).collect() };
    assert_eq!(keys(&a), keys(&b), "episodes of the resumed sweep");
    for (x, y) in a.iter().zip(&b) {
        let at = x.bytes().zip(y.bytes()).position(|(p, q)| p != q);
        assert!(
            at.is_none() && x.len() == y.len(),
            "records differ at byte {at:?}: …{}… vs …{}…",
            &x[at.unwrap_or(0).saturating_sub(60)..(at.unwrap_or(0) + 60).min(x.len())],
            &y[at.unwrap_or(0).saturating_sub(60)..(at.unwrap_or(0) + 60).min(y.len())]
        );
    }
    assert_eq!(
        std::fs::read(whole.join("summary.md")).unwrap(),
        std::fs::read(cut.join("summary.md")).unwrap()
    );

    // A journal line from another suite is refused with its line number.
    let mut text = std::fs::read_to_string(&journal).unwrap();
    text = text.replacen("\"scenario\":\"control-3-0\"", "\"scenario\":\"other\"", 1);
    std::fs::write(&journal, text).unwrap();
    let o = stovsg(&[
        "sweep",
        "--resume",
        cut.to_str().unwrap(),
        "--text-encoder",
        "lexical",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("episodes.jsonl: line 1: episode 0 is not this suite's"),
        "{err}"
    );
}

/// Every list and choice option is parsed by clap: a bad value is a usage error (exit 2) that
/// names the option and, for a choice, the values it takes; nothing runs.
#[test]
fn bad_option_values_are_usage_errors_naming_the_choices() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    let out = out.to_str().unwrap();
    for (args, names) in [
        (
            vec![
                "sweep",
                "--suite",
                "smoke",
                "--out",
                out,
                "--planners",
                "grounded,bogus",
            ],
            vec![
                "--planners",
                "bogus",
                "grounded",
                "naive",
                "subgraph",
                "lvlm-raw",
            ],
        ),
        (
            vec!["sweep", "--suite", "smoke", "--out", out, "--shard", "3/3"],
            vec!["--shard", "3/3", "0 ≤ i < n"],
        ),
        (
            vec![
                "sweep",
                "--suite",
                "smoke",
                "--out",
                out,
                "--scene-model",
                "truth",
            ],
            vec!["--scene-model", "truth", "perceived", "none"],
        ),
        (
            vec![
                "bench",
                "pick",
                "--trials",
                "1",
                "--scene-model",
                "perceived",
            ],
            vec!["--scene-model", "perceived", "none", "truth"],
        ),
        (
            vec!["generate", "--family", "nope", "--out", out],
            vec!["--family", "nope", "occlusion", "removed_target"],
        ),
        (
            vec![
                "run",
                "assets/scenarios/occlusion_after_command.toml",
                "--planner",
                "bogus",
            ],
            vec!["--planner", "bogus", "grounded"],
        ),
    ] {
        let o = stovsg(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for n in names {
            assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
        }
        assert!(!Path::new(out).exists(), "{args:?} wrote its output");
    }
}
