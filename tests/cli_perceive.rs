//! `robotd perceive` on recorded frames (PNG colour, 16-bit PNG depth): the JSON, the
//! annotated image, and bad input.

mod common;

use robotd::hardware::sim::camera::{CameraNoise, Intrinsics, RenderScene};
use robotd::ioa::dataset::head_camera;
use robotd::perception::frame_io::save_frame;
use robotd::perception::synthetic::random_scene;

/// Renders a 4-object scene and writes it as rgb.png and depth.png into `dir`; returns the
/// intrinsics argument and the scene's classes.
fn recorded(dir: &std::path::Path) -> (String, Vec<String>) {
    let spec = common::robot("mybot-ksr");
    let scene = random_scene(4, 11);
    let rs = RenderScene::from_scene(&scene, &|_| None);
    let k = Intrinsics::of(&spec.camera);
    let frame = rs.render(
        &head_camera(&spec, 0.9, 0.0),
        &k,
        &CameraNoise::default(),
        5,
    );
    save_frame(&frame, &dir.join("rgb.png"), &dir.join("depth.png")).unwrap();
    (
        format!("{},{},{},{}", k.fx, k.fy, k.cx, k.cy),
        scene.objects.iter().map(|o| o.class.clone()).collect(),
    )
}

fn p(dir: &std::path::Path, f: &str) -> String {
    dir.join(f).to_str().unwrap().to_owned()
}

#[test]
fn perceive_reports_the_plane_and_the_recognised_objects() {
    let dir = common::scratch("perceive-ok");
    let (k, classes) = recorded(&dir);
    let (rgb, depth, ann) = (
        p(&dir, "rgb.png"),
        p(&dir, "depth.png"),
        p(&dir, "seen.png"),
    );
    let args = [
        "perceive",
        "--rgb",
        &rgb,
        "--depth",
        &depth,
        "--intrinsics",
        &k,
        "--json",
        "--annotate",
        &ann,
    ];
    let (code, out, err) = common::run_robotd(common::repo(), &dir, &args);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let n = v["plane"]["normal"].as_array().unwrap();
    assert_eq!(n.len(), 3);
    assert!(v["plane"]["d"].as_f64().unwrap() > 0.3);
    let objects = v["objects"].as_array().unwrap();
    assert_eq!(objects.len(), classes.len(), "{out}");
    let mut seen: Vec<String> = objects
        .iter()
        .map(|o| o["class"].as_str().unwrap().to_owned())
        .collect();
    let mut truth = classes.clone();
    seen.sort();
    truth.sort();
    assert_eq!(seen, truth);
    for o in objects {
        assert!((0.0..=1.0).contains(&o["score"].as_f64().unwrap()));
        assert_eq!(o["centroid"].as_array().unwrap().len(), 3);
    }
    // The annotated image is a PNG of the frame's size.
    let png = std::fs::read(&ann).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 640);
    // The human-readable form names the classes and the stage timings.
    let (code, out, _) = common::run_robotd(common::repo(), &dir, &args[..7]);
    assert_eq!(code, 0);
    assert!(
        out.contains("table plane") && out.contains("stages:"),
        "{out}"
    );
    assert!(out.contains(&classes[0]), "{out}");
}

#[test]
fn perceive_refuses_bad_frames_and_models_with_clear_errors() {
    let dir = common::scratch("perceive-bad");
    let (k, _) = recorded(&dir);
    let run = |rgb: &str, depth: &str, k: &str, extra: &[&str]| {
        let mut a = vec![
            "perceive",
            "--rgb",
            rgb,
            "--depth",
            depth,
            "--intrinsics",
            k,
        ];
        a.extend_from_slice(extra);
        common::run_robotd(common::repo(), &dir, &a)
    };
    let (rgb, depth) = (p(&dir, "rgb.png"), p(&dir, "depth.png"));
    // A depth image of another size.
    let small = dir.join("small.png");
    let m = opencv::core::Mat::new_rows_cols_with_default(
        240,
        320,
        opencv::core::CV_16UC1,
        opencv::core::Scalar::all(900.0),
    )
    .unwrap();
    opencv::imgcodecs::imwrite(small.to_str().unwrap(), &m, &opencv::core::Vector::new()).unwrap();
    let (code, _, err) = run(&rgb, small.to_str().unwrap(), &k, &[]);
    assert_eq!(code, 2);
    assert!(
        err.contains("(640, 480)") && err.contains("(320, 240)"),
        "{err}"
    );
    // All-zero depth.
    let zero = dir.join("zero.png");
    let m = opencv::core::Mat::new_rows_cols_with_default(
        480,
        640,
        opencv::core::CV_16UC1,
        opencv::core::Scalar::all(0.0),
    )
    .unwrap();
    opencv::imgcodecs::imwrite(zero.to_str().unwrap(), &m, &opencv::core::Vector::new()).unwrap();
    let (code, _, err) = run(&rgb, zero.to_str().unwrap(), &k, &[]);
    assert_eq!(code, 2);
    assert!(err.contains("all zero"), "{err}");
    // An 8-bit colour image given as depth.
    let (code, _, err) = run(&rgb, &rgb, &k, &[]);
    assert_eq!(code, 2);
    assert!(err.contains("16-bit"), "{err}");
    // A missing file, bad intrinsics.
    let (code, _, err) = run(&p(&dir, "none.png"), &depth, &k, &[]);
    assert_eq!(code, 2);
    assert!(err.contains("none.png"), "{err}");
    let (code, _, err) = run(&rgb, &depth, "525,525,319.5", &[]);
    assert_eq!(code, 2);
    assert!(err.contains("fx,fy,cx,cy"), "{err}");
    // A missing model names the retraining command.
    let (code, _, err) = run(&rgb, &depth, &k, &["--model", &p(&dir, "none.onnx")]);
    assert_eq!(code, 2);
    assert!(
        err.contains("none.onnx") && err.contains("train_cnn.py"),
        "{err}"
    );
    // A view with almost no returns (nothing within range): reported, exit 1.
    let noise = dir.join("sparse.png");
    let mut m = opencv::core::Mat::new_rows_cols_with_default(
        480,
        640,
        opencv::core::CV_16UC1,
        opencv::core::Scalar::all(0.0),
    )
    .unwrap();
    for v in 0..5 {
        for u in 0..5 {
            *opencv::core::MatTrait::at_2d_mut::<u16>(&mut m, 200 + v, 300 + u).unwrap() = 1500;
        }
    }
    opencv::imgcodecs::imwrite(noise.to_str().unwrap(), &m, &opencv::core::Vector::new()).unwrap();
    let (code, _, err) = run(&rgb, noise.to_str().unwrap(), &k, &[]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("25 valid pixels"), "{err}");
}
