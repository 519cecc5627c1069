use super::*;

fn samples() -> Vec<Message> {
    vec![
        Message::Request {
            id: 0,
            method: "ping".into(),
            params: vec![],
        },
        Message::Request {
            id: 12,
            method: "moveByVelocityBodyFrame".into(),
            params: vec![
                Value::F64(1.0),
                Value::from(0),
                Value::from(-2),
                Value::F32(0.5),
                Value::from(0),
                Value::Map(vec![
                    (Value::from("is_rate"), Value::from(true)),
                    (Value::from("yaw_or_rate"), Value::F64(10.0)),
                ]),
                Value::from(""),
            ],
        },
        Message::Request {
            id: u32::MAX,
            method: "x".repeat(300),
            params: vec![Value::Binary(vec![7; 70_000])],
        },
        Message::Response {
            id: Some(3),
            error: Value::Nil,
            result: Value::from(true),
        },
        Message::Response {
            id: Some(4),
            error: Value::from("unknown method"),
            result: Value::Nil,
        },
        Message::Response {
            id: None,
            error: Value::from("malformed"),
            result: Value::Nil,
        },
        Message::Notify {
            method: "simPrintLogMessage".into(),
            params: vec![Value::from("hi")],
        },
    ]
}

fn encode_all(messages: &[Message]) -> Vec<u8> {
    let mut out = Vec::new();
    for m in messages {
        m.encode(&mut out);
    }
    out
}

/// The default limits with 1 MiB messages nested at most `max_depth` deep.
fn limits(max_depth: usize) -> Limits {
    Limits {
        max_message_bytes: 1 << 20,
        max_depth,
        ..Limits::default()
    }
}

#[test]
fn every_message_shape_round_trips() {
    for m in samples() {
        let mut bytes = Vec::new();
        m.encode(&mut bytes);
        let mut d = Decoder::new(Limits::default());
        d.feed(&bytes);
        assert_eq!(d.next_message().unwrap().as_ref(), Some(&m));
        assert_eq!(d.next_message().unwrap(), None);
        assert_eq!(d.buffered(), 0);
    }
}

#[test]
fn wire_shapes_match_msgpack_rpc() {
    // [0, 0, "ping", []] as msgpack-rpc-python sends it.
    let mut bytes = Vec::new();
    Message::Request {
        id: 0,
        method: "ping".into(),
        params: vec![],
    }
    .encode(&mut bytes);
    assert_eq!(
        bytes,
        [0x94, 0x00, 0x00, 0xa4, b'p', b'i', b'n', b'g', 0x90]
    );
    let mut bytes = Vec::new();
    encode_result(7, &true, &mut bytes);
    assert_eq!(bytes, [0x94, 0x01, 0x07, 0xc0, 0xc3]);
}

#[test]
fn frames_split_byte_by_byte_decode() {
    let all = samples();
    let bytes = encode_all(&all);
    let mut d = Decoder::new(Limits::default());
    let mut got = Vec::new();
    for b in &bytes {
        d.feed(std::slice::from_ref(b));
        while let Some(m) = d.next_message().unwrap() {
            got.push(m);
        }
    }
    assert_eq!(got, all);
}

#[test]
fn many_frames_in_one_read_decode() {
    let mut all = Vec::new();
    for i in 0..500 {
        all.push(Message::Request {
            id: i,
            method: "simGetCollisionInfo".into(),
            params: vec![Value::from("")],
        });
    }
    let bytes = encode_all(&all);
    let mut d = Decoder::new(Limits::default());
    d.feed(&bytes);
    let mut got = Vec::new();
    while let Some(m) = d.next_message().unwrap() {
        got.push(m);
    }
    assert_eq!(got, all);
}

#[test]
fn absurd_lengths_are_rejected_before_allocating() {
    let limits = limits(8);
    // An array header claiming 4 billion entries.
    let mut d = Decoder::new(limits);
    d.feed(&[0xdd, 0xff, 0xff, 0xff, 0xff]);
    assert!(matches!(d.next_message(), Err(RpcError::TooLarge { .. })));
    // ...and the stream stays failed.
    d.feed(&[0xc0]);
    assert!(d.next_message().is_err());
    // A bin32 of 3 GB inside a request.
    let mut d = Decoder::new(limits);
    d.feed(&[
        0x94, 0x00, 0x01, 0xa1, b'm', 0x91, 0xc6, 0xc0, 0x00, 0x00, 0x00,
    ]);
    let err = d.next_message().unwrap_err();
    assert!(err.to_string().contains("exceeds the limit"), "{err}");
}

#[test]
fn a_message_of_more_values_than_the_limit_is_rejected_before_decoding() {
    // 17 million nils: 17 MB on the wire, 540 MB as decoded values.
    let n = (1 << 24) + 1;
    let mut bytes = vec![0xdd];
    bytes.extend_from_slice(&(n as u32).to_be_bytes());
    bytes.resize(5 + n, 0xc0);
    let mut d = Decoder::new(Limits::default());
    d.feed(&bytes);
    let err = d.next_message().unwrap_err();
    assert!(
        matches!(err, RpcError::TooLarge { limit, .. } if limit == 1 << 24),
        "{err}"
    );
    // The same shape within the limit decodes (to an invalid RPC message:
    // its first element is nil), and the stream goes on.
    let mut d = Decoder::new(Limits::default());
    let mut small = vec![0xdc, 0x03, 0xe8];
    small.resize(3 + 1000, 0xc0);
    d.feed(&small);
    assert!(matches!(
        d.next_message(),
        Err(RpcError::InvalidMessage { .. })
    ));
    assert!(!d.is_failed());
}

#[test]
fn absurd_depth_is_rejected() {
    let limits = limits(16);
    let mut d = Decoder::new(limits);
    d.feed(&[0x91; 100_000]);
    assert!(matches!(
        d.next_message(),
        Err(RpcError::TooDeep { limit: 16 })
    ));
    // Just within the limit is fine.
    let mut v = Value::Nil;
    for _ in 0..14 {
        v = Value::Array(vec![v]);
    }
    let m = Message::Request {
        id: 1,
        method: "m".into(),
        params: vec![v],
    };
    let mut d = Decoder::new(limits);
    d.feed(&encode_all(std::slice::from_ref(&m)));
    assert_eq!(d.next_message().unwrap(), Some(m));
}

#[test]
fn valid_msgpack_that_is_not_rpc_is_an_error_but_the_stream_goes_on() {
    let mut bytes = Vec::new();
    rmpv::encode::write_value(&mut bytes, &Value::from("hello")).unwrap();
    rmpv::encode::write_value(
        &mut bytes,
        &Value::Array(vec![
            Value::from(0),
            Value::from(-1),
            Value::from("m"),
            Value::Array(vec![]),
        ]),
    )
    .unwrap();
    rmpv::encode::write_value(&mut bytes, &Value::Array(vec![Value::from(9)])).unwrap();
    Message::Request {
        id: 5,
        method: "ping".into(),
        params: vec![],
    }
    .encode(&mut bytes);
    let mut d = Decoder::new(Limits::default());
    d.feed(&bytes);
    let e1 = d.next_message().unwrap_err().to_string();
    assert!(e1.contains("expected an array, got a string"), "{e1}");
    let e2 = d.next_message().unwrap_err().to_string();
    assert!(e2.contains("msgid"), "{e2}");
    let e3 = d.next_message().unwrap_err().to_string();
    assert!(e3.contains("first element"), "{e3}");
    assert!(matches!(
        d.next_message().unwrap(),
        Some(Message::Request { id: 5, .. })
    ));
}

#[test]
fn reserved_marker_fails_the_stream() {
    let mut d = Decoder::new(Limits::default());
    d.feed(&[0x94, 0x00, 0xc1]);
    let e = d.next_message().unwrap_err().to_string();
    assert!(e.contains("0xc1"), "{e}");
}

#[test]
fn struct_values_are_maps_with_field_names_and_ints_read_as_floats() {
    #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq)]
    struct V {
        x_val: f32,
        y_val: f32,
    }
    let v = to_value(&V {
        x_val: 1.5,
        y_val: -2.0,
    });
    let Value::Map(entries) = &v else {
        panic!("{v}")
    };
    assert_eq!(entries[0].0, Value::from("x_val"));
    // Keys in another order, an int for a float, an unknown key: all fine.
    let sent = Value::Map(vec![
        (Value::from("extra"), Value::from(3)),
        (Value::from("y_val"), Value::from(6)),
        (Value::from("x_val"), Value::F64(5.0)),
    ]);
    assert_eq!(
        from_value::<V>(sent).unwrap(),
        V {
            x_val: 5.0,
            y_val: 6.0
        }
    );
    let err = from_value::<V>(Value::from("nope")).unwrap_err();
    assert!(err.contains("expected V"), "{err}");
}
