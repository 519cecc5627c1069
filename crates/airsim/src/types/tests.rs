use super::*;
use crate::rpc::{from_value, to_value};
use rmpv::Value;

fn map(entries: &[(&str, Value)]) -> Value {
    Value::Map(
        entries
            .iter()
            .map(|(k, v)| (Value::from(*k), v.clone()))
            .collect(),
    )
}

#[test]
#[allow(clippy::approx_constant)] // the captured wire example's numbers
fn pose_as_the_python_client_sends_it() {
    // simSetVehiclePose's pose from the captured wire example: ints, x,y,z,w order.
    let sent = map(&[
        (
            "position",
            map(&[
                ("x_val", Value::from(5)),
                ("y_val", Value::from(6)),
                ("z_val", Value::from(-7)),
            ]),
        ),
        (
            "orientation",
            map(&[
                ("x_val", Value::from(0)),
                ("y_val", Value::from(0)),
                ("z_val", Value::F64(0.7071)),
                ("w_val", Value::F64(0.7071)),
            ]),
        ),
    ]);
    let pose: Pose = from_value(sent).unwrap();
    assert_eq!(pose.position, Vector3r::new(5.0, 6.0, -7.0));
    let sim = pose.to_sim();
    assert!(
        (sim.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-3,
        "{sim:?}"
    );
}

#[test]
fn structs_go_out_as_maps_with_airsim_names() {
    let d = DetectionInfo {
        name: "Person_1".into(),
        ..Default::default()
    };
    let Value::Map(entries) = to_value(&d) else {
        panic!()
    };
    let keys: Vec<_> = entries
        .iter()
        .map(|(k, _)| k.as_str().unwrap().to_string())
        .collect();
    assert_eq!(
        keys,
        ["name", "geo_point", "box2D", "box3D", "relative_pose"]
    );
    let r = ImageResponse {
        image_data_uint8: ByteBuf::from(vec![1, 2, 3]),
        ..Default::default()
    };
    let Value::Map(entries) = to_value(&r) else {
        panic!()
    };
    assert_eq!(
        entries[0],
        (
            Value::from("image_data_uint8"),
            Value::Binary(vec![1, 2, 3])
        )
    );
}

#[test]
fn missing_unknown_and_float_valued_keys() {
    let sent = map(&[
        ("has_collided", Value::from(true)),
        ("time_stamp", Value::F64(1.5e9)),
        ("object_id", Value::from(3)),
        ("something_new", Value::from("ignored")),
    ]);
    let c: CollisionInfo = from_value(sent).unwrap();
    assert!(c.has_collided);
    assert_eq!(c.time_stamp, 1_500_000_000);
    assert_eq!(c.object_id, 3);
    assert_eq!(c.object_name, "");
    assert_eq!(CollisionInfo::default().object_id, -1);
    let err = from_value::<CollisionInfo>(map(&[("object_id", Value::F64(2.5))])).unwrap_err();
    assert!(err.contains("expected an integer, got 2.5"), "{err}");
}

#[test]
fn image_bytes_accepted_as_bin_str_or_int_array() {
    for (v, want) in [
        (Value::Binary(vec![9, 8]), vec![9, 8]),
        (Value::from("ab"), b"ab".to_vec()),
        (
            Value::Array(vec![Value::from(1), Value::from(255)]),
            vec![1, 255],
        ),
    ] {
        let r: ImageResponse =
            from_value(map(&[("image_data_uint8", v), ("width", Value::from(2))])).unwrap();
        assert_eq!(r.image_data_uint8.into_vec(), want);
        assert_eq!(r.width, 2);
    }
}

#[test]
fn every_struct_round_trips() {
    let s = MultirotorState {
        collision: CollisionInfo {
            has_collided: true,
            object_name: "Wall".into(),
            time_stamp: 7,
            ..Default::default()
        },
        kinematics_estimated: KinematicsState {
            position: Vector3r::new(1.0, 2.0, -3.0),
            orientation: Quaternionr::from_euler(0.1, 0.2, 0.3),
            ..Default::default()
        },
        gps_location: GeoPoint {
            latitude: 47.6,
            longitude: -122.1,
            altitude: 120.0,
        },
        timestamp: 99,
        landed_state: landed_state::FLYING,
        rc_data: RCData {
            switches: 3,
            ..Default::default()
        },
    };
    assert_eq!(from_value::<MultirotorState>(to_value(&s)).unwrap(), s);
    let d = DetectionInfo {
        name: "Person_1".into(),
        box2d: Box2D {
            min: Vector2r {
                x_val: 1.0,
                y_val: 2.0,
            },
            max: Vector2r {
                x_val: 3.0,
                y_val: 4.0,
            },
        },
        box3d: Box3D {
            min: Vector3r::new(1.0, 2.0, 3.0),
            max: Vector3r::new(4.0, 5.0, 6.0),
        },
        relative_pose: Pose::default(),
        geo_point: GeoPoint::default(),
    };
    assert_eq!(from_value::<DetectionInfo>(to_value(&d)).unwrap(), d);
    let q = ImageRequest {
        camera_name: "0".into(),
        image_type: 2,
        pixels_as_float: true,
        compress: false,
    };
    assert_eq!(from_value::<ImageRequest>(to_value(&q)).unwrap(), q);
    let y = YawMode {
        is_rate: false,
        yaw_or_rate: 90.0,
    };
    assert_eq!(from_value::<YawMode>(to_value(&y)).unwrap(), y);
    let c = CameraInfo {
        fov: 90.0,
        ..Default::default()
    };
    assert_eq!(from_value::<CameraInfo>(to_value(&c)).unwrap(), c);
}

#[test]
fn quaternion_euler_matches_airsim_convention() {
    // Yaw of +90 degrees about z (down) turns the nose from north to east.
    let q = Quaternionr::from_euler(0.0, 0.0, std::f32::consts::FRAC_PI_2);
    let r = glam::Quat::from_xyzw(q.x_val, q.y_val, q.z_val, q.w_val);
    let nose = r * glam::Vec3::X;
    assert!((nose - glam::Vec3::Y).length() < 1e-6, "{nose}");
    // Same as glam's ZYX Tait-Bryan (yaw, pitch, roll), and back again.
    for &(p, r, y) in &[
        (0.3f32, -0.2f32, 2.5f32),
        (-1.2, 0.7, -3.0),
        (0.0, 0.0, 0.0),
    ] {
        let q = Quaternionr::from_euler(p, r, y);
        let g = glam::Quat::from_euler(glam::EulerRot::ZYX, y, p, r);
        let dot = q.w_val * g.w + q.x_val * g.x + q.y_val * g.y + q.z_val * g.z;
        assert!((dot.abs() - 1.0).abs() < 1e-5);
        let (p2, r2, y2) = q.to_euler();
        assert!(
            (p - p2).abs() < 1e-5 && (r - r2).abs() < 1e-5 && (y - y2).abs() < 1e-5,
            "{p2} {r2} {y2}"
        );
    }
    // A sim pose and back.
    let pose = skyfollow_sim::Pose {
        position: glam::Vec3::new(1.0, -2.0, -1.5),
        yaw: -1.0,
        pitch: 0.1,
        roll: 0.05,
    };
    let back = Pose::from_sim(&pose).to_sim();
    assert!((back.yaw - pose.yaw).abs() < 1e-5 && (back.pitch - pose.pitch).abs() < 1e-5);
}
