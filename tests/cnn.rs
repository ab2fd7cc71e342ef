//! CNN object recognition: accuracy on held-out renders, the model file's errors, and the
//! dataset writer.

mod common;

use robotd::ioa::dataset::{
    Viewpoint, scene_object_crops, scene_samples, scene_seed, write_dataset,
};
use robotd::perception::cnn::{CALIBRATE, Classifier, CnnError, RETRAIN, open_set_path};
use robotd::perception::synthetic;
use robotd::task::{Scene, SceneObject, ShapeSpec};

fn model() -> std::path::PathBuf {
    common::data().path().join("models/object-cnn.onnx")
}

/// `n` held-out crops (dataset seed 7: the shipped model was trained on seed 1 and its
/// unknown-object detector calibrated on seed 2) seen from `view`, alternating between the
/// camera's full resolution and the 2x2 binning a run reads.
fn held_out(view: Viewpoint, n: usize) -> (Vec<Vec<f32>>, Vec<usize>) {
    let spec = common::robot("mybot-ksr");
    let (mut inputs, mut labels) = (Vec::new(), Vec::new());
    let mut i = 0;
    while labels.len() < n {
        for s in scene_samples(&spec, scene_seed(7, i), view, 1 + (i % 2) as u32).unwrap() {
            inputs.push(s.input);
            labels.push(s.label);
        }
        i += 1;
    }
    inputs.truncate(n);
    labels.truncate(n);
    (inputs, labels)
}

#[test]
fn the_shipped_cnn_classifies_at_least_97_percent_of_500_held_out_crops() {
    let mut cnn = Classifier::load(&model()).unwrap();
    let (inputs, labels) = held_out(Viewpoint::Beside, 500);
    let got = cnn.classify(&inputs).unwrap();
    let correct = got
        .iter()
        .zip(&labels)
        .filter(|(g, l)| g.index == **l)
        .count();
    let acc = correct as f64 / 500.0;
    let unknown = got.iter().filter(|r| !r.known).count();
    eprintln!("held-out accuracy {correct}/500 beside the table, {unknown} called unknown");
    assert!(acc >= 0.97, "accuracy {acc}");
    // The detector's threshold is the 99.5 % quantile of its calibration crops: about 1 known
    // object in 200 is called unknown, and never more than 1 in 50.
    assert!(unknown <= 10, "{unknown} of 500 known crops called unknown");
    // Every class is among the held-out crops and the scores are probabilities.
    for k in 0..cnn.classes.len() {
        assert!(
            labels.contains(&k),
            "class {k} missing from the held-out set"
        );
    }
    assert!(got.iter().all(|r| (0.0..=1.0).contains(&r.score)));
}

#[test]
fn seen_from_further_back_the_shipped_cnn_still_classifies_nine_in_ten_and_calls_few_unknown() {
    // The CNN was trained on views from beside the table only; the robot also sees the table
    // from up to 1.3 m further back while it walks up, where objects are a few pixels wide.
    let mut cnn = Classifier::load(&model()).unwrap();
    let (inputs, labels) = held_out(Viewpoint::Approaching, 300);
    let got = cnn.classify(&inputs).unwrap();
    let correct = got
        .iter()
        .zip(&labels)
        .filter(|(g, l)| g.index == **l)
        .count();
    let unknown = got.iter().filter(|r| !r.known).count();
    eprintln!("held-out accuracy {correct}/300 from further back, {unknown} called unknown");
    assert!(correct >= 270, "{correct} of 300 correct");
    assert!(unknown <= 6, "{unknown} of 300 known crops called unknown");
}

/// A scene of one object of no class the CNN knows, somewhere on the pour table.
fn novel_scene(shape: ShapeSpec, color: [f64; 3], at: (f64, f64)) -> Scene {
    let table = synthetic::table();
    let top = table.center[2] + table.half_extents[2];
    let half_h = match shape {
        ShapeSpec::Box { half_extents } => half_extents[2],
        ShapeSpec::Cylinder { height, .. } => height / 2.0,
        ShapeSpec::Sphere { radius } => radius,
        ShapeSpec::Container { height, .. } => height / 2.0,
        ShapeSpec::Tray { half_extents, .. } | ShapeSpec::Slotted { half_extents, .. } => {
            half_extents[2]
        }
    };
    Scene {
        particles: Vec::new(),
        moves: Vec::new(),
        placement: None,
        table: Some(table),
        objects: vec![SceneObject {
            name: "novel".into(),
            class: "novel".into(),
            shape,
            mass: 0.3,
            position: [at.0, at.1, top + half_h],
            rpy: [0.0, 0.0, 0.4],
            color,
            jitter: 0.0,
        }],
    }
}

#[test]
fn objects_of_no_known_class_are_called_unknown_and_a_closed_set_cnn_would_name_them() {
    let spec = common::robot("mybot-ksr");
    let mut cnn = Classifier::load(&model()).unwrap();
    let mut closed = Classifier::load_closed_set(&model()).unwrap();
    // Five objects unlike the eleven classes in shape, size or colour.
    let novel = [
        (
            "green ball",
            ShapeSpec::Sphere { radius: 0.045 },
            [0.1, 0.8, 0.1],
        ),
        (
            "purple can",
            ShapeSpec::Cylinder {
                radius: 0.04,
                height: 0.12,
            },
            [0.5, 0.1, 0.6],
        ),
        (
            "orange ball",
            ShapeSpec::Sphere { radius: 0.035 },
            [0.95, 0.5, 0.05],
        ),
        // (A black box was one until the toy box became a class.)
        (
            "cyan tub",
            ShapeSpec::Cylinder {
                radius: 0.05,
                height: 0.08,
            },
            [0.1, 0.8, 0.85],
        ),
        (
            "red ball",
            ShapeSpec::Sphere { radius: 0.04 },
            [0.85, 0.1, 0.1],
        ),
    ];
    // Four spots, the first two seen beside the table and the others from further back.
    let spots = [(0.45, -0.15), (0.55, 0.1), (0.4, 0.2), (0.6, -0.05)];
    let (mut seen, mut unknown, mut closed_unknown) = (0, 0, 0);
    for (k, (name, shape, color)) in novel.iter().enumerate() {
        let (mut n, mut u) = (0, 0);
        for (j, &at) in spots.iter().enumerate() {
            let scene = novel_scene(shape.clone(), *color, at);
            let seed = (k * spots.len() + j) as u64;
            let view = if j < 2 {
                Viewpoint::Beside
            } else {
                Viewpoint::Approaching
            };
            let crops: Vec<Vec<f32>> =
                scene_object_crops(&spec, &scene, seed, view, 1 + (j % 2) as u32)
                    .unwrap()
                    .into_iter()
                    .filter(|c| c.1 == "novel")
                    .map(|c| c.0)
                    .collect();
            let got = cnn.classify(&crops).unwrap();
            n += got.len();
            u += got.iter().filter(|r| !r.known).count();
            closed_unknown += closed
                .classify(&crops)
                .unwrap()
                .iter()
                .filter(|r| !r.known)
                .count();
            // Novelty is reported with the nearest class's guess.
            assert!(
                got.iter()
                    .all(|r| r.novelty > 0.0 && r.index < cnn.classes.len())
            );
        }
        eprintln!("{name}: {u} of {n} crops unknown");
        assert!(n >= 3, "{name} was seen in {n} of 4 scenes");
        assert!(
            u * 4 >= n * 3,
            "{name}: only {u} of {n} crops called unknown"
        );
        seen += n;
        unknown += u;
    }
    assert!(
        unknown * 10 >= seen * 9,
        "{unknown} of {seen} novel crops called unknown"
    );
    // The criterion fails for the network without its detector: every novel object is then
    // forced into one of the eleven classes.
    assert_eq!(closed_unknown, 0);
}

#[test]
fn a_missing_or_corrupt_unknown_object_detector_names_its_file_and_the_calibration_command() {
    let dir = common::scratch("cnn-openset");
    let copy = |name: &str| {
        let m = dir.join(name);
        std::fs::copy(model(), &m).unwrap();
        std::fs::copy(model().with_extension("json"), m.with_extension("json")).unwrap();
        m
    };
    let shipped = std::fs::read_to_string(open_set_path(&model())).unwrap();
    let check = |m: &std::path::Path, says: &str| {
        let e = Classifier::load(m).err().unwrap();
        assert!(matches!(e, CnnError::OpenSet { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains(".openset.json") && msg.contains(CALIBRATE) && msg.contains(says),
            "{msg}"
        );
    };
    check(&copy("none.onnx"), "No such file");
    let m = copy("cut.onnx");
    std::fs::write(open_set_path(&m), &shipped[..shipped.len() / 2]).unwrap();
    check(&m, "EOF");
    let m = copy("layer.onnx");
    std::fs::write(
        open_set_path(&m),
        shipped.replace("head.2/Relu", "no/such/layer"),
    )
    .unwrap();
    check(&m, "no/such/layer");
    let mut v: serde_json::Value = serde_json::from_str(&shipped).unwrap();
    v["classes"][0] = "teapot".into();
    let m = copy("classes.onnx");
    std::fs::write(open_set_path(&m), v.to_string()).unwrap();
    check(&m, "teapot");
    // The closed-set loader needs no detector.
    assert!(Classifier::load_closed_set(&dir.join("none.onnx")).is_ok());
}

#[test]
fn a_missing_or_corrupt_model_names_the_path_and_the_retraining_command() {
    let dir = common::scratch("cnn-model");
    let missing = dir.join("none.onnx");
    let e = Classifier::load(&missing).err().unwrap();
    assert!(matches!(e, CnnError::Missing { .. }));
    let msg = e.to_string();
    assert!(msg.contains("none.onnx") && msg.contains(RETRAIN), "{msg}");

    let corrupt = dir.join("corrupt.onnx");
    std::fs::write(&corrupt, b"this is not a protobuf").unwrap();
    std::fs::copy(
        model().with_extension("json"),
        corrupt.with_extension("json"),
    )
    .unwrap();
    let e = Classifier::load(&corrupt).err().unwrap();
    assert!(matches!(e, CnnError::Corrupt { .. }), "{e}");
    assert!(e.to_string().contains("corrupt.onnx") && e.to_string().contains(RETRAIN));

    // A sidecar listing other classes than the network has outputs.
    let wrong = dir.join("wrong.onnx");
    std::fs::copy(model(), &wrong).unwrap();
    std::fs::write(wrong.with_extension("json"), r#"{"classes": ["a", "b"]}"#).unwrap();
    let e = Classifier::load(&wrong).err().unwrap();
    assert!(
        matches!(
            e,
            CnnError::Classes {
                outputs: 11,
                classes: 2,
                ..
            }
        ),
        "{e}"
    );
    // No sidecar at all.
    let lone = dir.join("lone.onnx");
    std::fs::copy(model(), &lone).unwrap();
    assert!(matches!(
        Classifier::load(&lone).err().unwrap(),
        CnnError::Corrupt { .. }
    ));
}

#[test]
fn datasets_are_reproducible_from_their_seed_and_readable_as_npy() {
    let spec = common::robot("mybot-ksr");
    let dir = common::scratch("cnn-dataset");
    let (a, b, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
    let sa = write_dataset(&spec, &a, 4, 3, |_| std::ops::ControlFlow::Continue(())).unwrap();
    write_dataset(&spec, &b, 4, 3, |_| std::ops::ControlFlow::Continue(())).unwrap();
    write_dataset(&spec, &c, 4, 4, |_| std::ops::ControlFlow::Continue(())).unwrap();
    let read = |d: &std::path::Path| std::fs::read(d.join("inputs.npy")).unwrap();
    assert_eq!(read(&a), read(&b));
    assert_ne!(read(&a), read(&c));
    assert!(sa.crops > 0);
    // The NumPy header: magic, version 1.0, a 64-byte aligned header with the shape.
    let bytes = read(&a);
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + hlen) % 64, 0);
    let header = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
    assert!(
        header.contains(&format!("'shape': ({}, 5, 32, 32)", sa.crops)),
        "{header}"
    );
    assert_eq!(bytes.len(), 10 + hlen + sa.crops * 5 * 32 * 32 * 4);
    let labels = std::fs::read(a.join("labels.npy")).unwrap();
    let lh = u16::from_le_bytes([labels[8], labels[9]]) as usize;
    assert_eq!(labels.len(), 10 + lh + sa.crops * 8);
}

#[test]
fn dataset_calibrate_writes_a_detector_that_loads_and_refuses_bad_input() {
    let dir = common::scratch("cnn-calibrate");
    let m = dir.join("copy.onnx");
    std::fs::copy(model(), &m).unwrap();
    std::fs::copy(model().with_extension("json"), m.with_extension("json")).unwrap();
    let ms = m.to_str().unwrap();
    let (code, out, err) = common::run_robotd(
        common::repo(),
        &dir,
        &[
            "dataset",
            "--calibrate",
            ms,
            "--scenes",
            "40",
            "--seed",
            "5",
            "--json",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["layer"], "onnx_node!/net/head/head.2/Relu");
    assert_eq!(v["dim"], 128);
    assert!(v["crops"].as_u64().unwrap() > 20, "{v}");
    assert!(err.contains("rendered 40/40 scenes"), "{err}");
    let cnn = Classifier::load(&m).unwrap();
    let o = cnn.open_set().unwrap();
    assert_eq!(o.file().calibration.seed, 5);
    assert!(o.threshold() > 0.0 && o.threshold() == v["threshold"].as_f64().unwrap());
    // Bad input exits 2 and says why: a missing model, a layer it does not have, and --out
    // beside --calibrate.
    let none = dir.join("none.onnx");
    let (code, _, err) = common::run_robotd(
        common::repo(),
        &dir,
        &["dataset", "--calibrate", none.to_str().unwrap()],
    );
    assert_eq!(code, 2);
    assert!(err.contains("none.onnx"), "{err}");
    let (code, _, err) = common::run_robotd(
        common::repo(),
        &dir,
        &[
            "dataset",
            "--calibrate",
            ms,
            "--scenes",
            "2",
            "--layer",
            "conv9",
        ],
    );
    assert_eq!(code, 2);
    assert!(
        err.contains("no layer 'conv9'") && err.contains("Relu"),
        "{err}"
    );
    let (code, _, err) = common::run_robotd(
        common::repo(),
        &dir,
        &["dataset", "--calibrate", ms, "--out", "x"],
    );
    assert_eq!(code, 2, "{err}");
}
