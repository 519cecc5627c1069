//! The `ssdlite` detector on real photographs (scikit-image's `astronaut.png`
//! and `coffee.png`), with the real model. `scripts/fetch-test-assets.sh`
//! puts them in place; without them these tests print why and pass, unless
//! `SKYFOLLOW_REQUIRE_MODELS=1`, which makes a missing file a failure (CI).
//! With either engine: tract (`--features ssdlite`) or onnxruntime
//! (`--features onnxruntime`, the model converted by scripts/ssdlite-onnx.sh).
#![cfg(any(feature = "ssdlite", feature = "onnxruntime"))]

use skyfollow_detect::testing::{photo, ssdlite_setup};
use skyfollow_detect::SsdliteDetector;
use skyfollow_sim::{Frame, ImageType};
use skyfollow_task::detector::{iou, Detector};
use skyfollow_viz::image_io::load_rgb;

/// Both assets, or `None` (skipped).
fn setup(name: &str) -> Option<(SsdliteDetector, Frame)> {
    let ((model, config), image) = (ssdlite_setup()?, photo(name)?);
    let detector = SsdliteDetector::load(&model, &config).expect("the fetched model loads");
    let frame = Frame {
        scene: Some(load_rgb(&image).unwrap()),
        ..Default::default()
    };
    Some((detector, frame))
}

#[test]
fn finds_the_astronaut_with_a_box_that_covers_her() {
    let Some((mut detector, frame)) = setup("astronaut.png") else {
        return;
    };
    assert_eq!(detector.required_images(), &[ImageType::Scene]);
    let found = detector.detect(&frame).unwrap();
    eprintln!("astronaut: {found:?}");
    assert_eq!(found.len(), 1, "one person: {found:?}");
    let person = &found[0];
    assert_eq!(person.class, "person");
    assert!(person.score > 0.5, "score {}", person.score);
    // Set by hand once from the picture (512x512): hair top to the bottom
    // edge, left shoulder to right shoulder.
    let by_hand = [20.0 / 512.0, 15.0 / 512.0, 365.0 / 512.0, 1.0];
    let overlap = iou(&person.bbox, &by_hand);
    assert!(
        overlap >= 0.5,
        "IoU {overlap} of {:?} with {by_hand:?}",
        person.bbox
    );
}

#[test]
fn finds_nobody_in_a_coffee_cup_or_a_blank_frame() {
    let Some((mut detector, frame)) = setup("coffee.png") else {
        return;
    };
    let found = detector.detect(&frame).unwrap();
    assert!(found.is_empty(), "coffee: {found:?}");
    let mut blank = frame.scene.clone().unwrap();
    blank.data.fill(128);
    let found = detector
        .detect(&Frame {
            scene: Some(blank),
            ..Default::default()
        })
        .unwrap();
    assert!(found.is_empty(), "blank: {found:?}");
    // The detector needs a scene image and says so.
    let err = detector.detect(&Frame::default()).unwrap_err().to_string();
    assert!(err.contains("Scene"), "{err}");
}

#[test]
fn same_picture_same_numbers() {
    let Some((mut detector, frame)) = setup("astronaut.png") else {
        return;
    };
    let a = detector.detect(&frame).unwrap();
    let b = detector.detect(&frame).unwrap();
    assert_eq!(a, b);
}
