//! CNN object recognition: accuracy on held-out renders, the model file's errors, and the
//! dataset writer.

mod common;

use robotd::ioa::dataset::{scene_samples, scene_seed, write_dataset};
use robotd::perception::cnn::{Classifier, CnnError, RETRAIN};

fn model() -> std::path::PathBuf {
    common::data().path().join("models/object-cnn.onnx")
}

#[test]
fn the_shipped_cnn_classifies_at_least_97_percent_of_500_held_out_crops() {
    let spec = common::robot("mybot-ksr");
    let mut cnn = Classifier::load(&model()).unwrap();
    // The shipped model was trained on dataset seed 1; seed 7 shares no scene with it.
    let mut inputs = Vec::new();
    let mut labels = Vec::new();
    let mut i = 0;
    while labels.len() < 500 {
        for s in scene_samples(&spec, scene_seed(7, i)).unwrap() {
            inputs.push(s.input);
            labels.push(s.label);
        }
        i += 1;
    }
    inputs.truncate(500);
    labels.truncate(500);
    let got = cnn.classify(&inputs).unwrap();
    let correct = got
        .iter()
        .zip(&labels)
        .filter(|(g, l)| g.index == **l)
        .count();
    let acc = correct as f64 / 500.0;
    eprintln!("held-out accuracy {correct}/500 from {i} scenes");
    assert!(acc >= 0.97, "accuracy {acc}");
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
    let sa = write_dataset(&spec, &a, 4, 3, |_| {}).unwrap();
    write_dataset(&spec, &b, 4, 3, |_| {}).unwrap();
    write_dataset(&spec, &c, 4, 4, |_| {}).unwrap();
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
