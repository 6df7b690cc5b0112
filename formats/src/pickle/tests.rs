use std::sync::Arc;

use super::*;

fn rgb_array(h: usize, w: usize, seed: u8) -> Value {
    let data = (0..h * w * 3).map(|i| (i as u8).wrapping_mul(31).wrapping_add(seed)).collect();
    Value::Array(Arc::new(NdArray {
        dtype: Dtype::parse("u1").unwrap(),
        shape: vec![h, w, 3],
        fortran_order: false,
        data,
    }))
}

fn sample() -> Value {
    Value::Dict(vec![
        (Value::Str("img".into()), Value::List(vec![rgb_array(4, 5, 1), rgb_array(200, 150, 2)])),
        (
            Value::Str("traj".into()),
            Value::List(vec![Value::List(vec![Value::Tuple(vec![Value::Float(1.5), Value::Float(-2.25)])])]),
        ),
        (Value::Str("name".into()), Value::List(vec![Value::Str("AUTOLab/x".into()), Value::Str("é".into())])),
        (Value::Str("n".into()), Value::Tuple(vec![Value::Int(-1), Value::Int(300), Value::Int(1 << 40), Value::None])),
    ])
}

#[test]
fn writer_output_reads_back() {
    for numpy in [NumpyModule::Core, NumpyModule::UnderscoreCore] {
        let bytes = pickle_protocol4(&sample(), numpy, true);
        assert_eq!(&bytes[..3], &[0x80, 4, opcodes::FRAME]);
        assert_eq!(unpickle(&bytes).unwrap(), sample(), "{numpy:?}");
    }
    // Python floats (not numpy scalars) read back the same.
    assert_eq!(unpickle(&pickle_protocol4(&sample(), NumpyModule::Core, false)).unwrap(), sample());
}

#[test]
fn large_arrays_are_written_outside_frames() {
    let bytes = pickle_protocol4(&sample(), NumpyModule::Core, true);
    // The 90000-byte image payload must follow a BINBYTES header directly, not inside a FRAME.
    let header = [&[opcodes::BINBYTES][..], &90000u32.to_le_bytes()].concat();
    let at = bytes.windows(5).position(|w| w == header.as_slice()).expect("BINBYTES header");
    let frame = bytes[..at].iter().rposition(|&b| b == opcodes::FRAME).unwrap();
    let frame_len = u64::from_le_bytes(bytes[frame + 1..frame + 9].try_into().unwrap()) as usize;
    assert_eq!(frame + 9 + frame_len, at, "the frame before the large bytes ends right at its header");
}

#[test]
fn foreign_globals_are_refused_by_name() {
    // Protocol 2: GLOBAL 'os system', the classic.
    let evil = b"\x80\x02cos\nsystem\nq\x00X\x02\x00\x00\x00lsq\x01\x85q\x02Rq\x03.";
    let e = unpickle(evil).unwrap_err();
    assert!(matches!(&e, PickleError::Global { module, name, .. } if module == "os" && name == "system"), "{e}");
    assert!(e.to_string().contains("`os.system` refused"), "{e}");
    // Protocol 4: STACK_GLOBAL builtins.eval.
    let evil4 = b"\x80\x04\x8c\x08builtins\x94\x8c\x04eval\x94\x93\x94.";
    assert!(unpickle(evil4).unwrap_err().to_string().contains("`builtins.eval` refused"));
}

#[test]
fn foreign_opcodes_are_refused_by_name() {
    // INST 'os system' executes on load in CPython.
    let e = unpickle(b"(S'ls'\nios\nsystem\n.").unwrap_err().to_string();
    assert!(e.contains("STRING") || e.contains("INST"), "{e}");
    let e = unpickle(b"\x80\x04\x81.").unwrap_err().to_string();
    assert!(e.contains("0x81 NEWOBJ refused"), "{e}");
    let e = unpickle(b"\x80\x04}\x94\x8f.").unwrap_err().to_string();
    assert!(e.contains("EMPTY_SET"), "{e}");
}

#[test]
fn truncated_and_malformed_pickles_fail_cleanly() {
    let bytes = pickle_protocol4(&sample(), NumpyModule::Core, true);
    for cut in [1, 2, 20, bytes.len() / 2, bytes.len() - 1] {
        assert!(unpickle(&bytes[..cut]).is_err(), "cut at {cut}");
    }
    // A BUILD state whose bytes do not match the shape.
    let mut bad = sample();
    if let Value::Dict(items) = &mut bad
        && let Value::List(imgs) = &mut items[0].1
        && let Value::Array(a) = &mut imgs[0]
    {
        Arc::make_mut(a).shape = vec![4, 5, 4];
    }
    let e = unpickle(&pickle_protocol4(&bad, NumpyModule::Core, true)).unwrap_err().to_string();
    assert!(e.contains("needs Some(80) bytes, has 60"), "{e}");
}

#[test]
fn long_lists_use_batches() {
    let v = Value::List((0..2500).map(Value::Int).collect());
    let bytes = pickle_protocol4(&v, NumpyModule::Core, false);
    // 1000 + 1000 + 500: three MARK … APPENDS batches, the last ending just before STOP.
    assert_eq!(&bytes[bytes.len() - 2..], &[opcodes::APPENDS, opcodes::STOP]);
    assert_eq!(unpickle(&bytes).unwrap(), v);
}

#[test]
fn shared_reference_bombs_are_refused() {
    // L0 = []; Lk = [Lk-1, Lk-1] via BINGET, 40 deep: 2^40 nodes if expanded naively.
    let mut p = vec![0x80, 4, opcodes::EMPTY_LIST, opcodes::MEMOIZE, opcodes::POP];
    for k in 0..40u8 {
        p.extend([opcodes::EMPTY_LIST, opcodes::MEMOIZE, opcodes::MARK, opcodes::BINGET, k, opcodes::BINGET, k]);
        p.extend([opcodes::APPENDS, opcodes::POP]);
    }
    p.extend([opcodes::BINGET, 40]);
    p.push(opcodes::STOP);
    let e = unpickle(&p).unwrap_err().to_string();
    assert!(e.contains("too many objects"), "{e}");
}
