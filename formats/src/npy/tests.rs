use super::*;
use std::process::Command;

const K: [[f64; 3]; 3] = [[1000.5, 0.0, 960.25], [0.0, 998.75, 540.5], [0.0, 0.0, 1.0]];

#[test]
fn matrix3_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("intrin.npy");
    write_matrix3(&path, &K).unwrap();
    assert_eq!(read_matrix3(&path).unwrap(), K);
    // The header is what numpy writes: magic, v1, little-endian f8, C order.
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let header = String::from_utf8_lossy(&bytes[10..]);
    assert!(header.contains("'descr': '<f8'") && header.contains("'fortran_order': False"), "{header}");
}

#[test]
fn f32_is_widened_and_shape_checked() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.npy");
    write_npy_f32(&path, &[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.5, 6.0]).unwrap();
    let a = read_npy_f64(&path).unwrap();
    assert_eq!(a.shape, vec![2, 3]);
    assert_eq!(a.data, vec![1.0, 2.0, 3.0, 4.0, 5.5, 6.0]);
    let err = read_matrix3(&path).unwrap_err();
    assert!(matches!(err, NpyError::Shape { .. }) && err.to_string().contains("a.npy"), "{err}");
}

#[test]
fn fortran_order_is_read_in_c_order() {
    // Hand-built v1 file: 2×3 f8, Fortran order, values stored column by column.
    let header = "{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3), }";
    let mut h = header.to_string();
    while !(10 + h.len() + 1).is_multiple_of(64) {
        h.push(' ');
    }
    h.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(h.len() as u16).to_le_bytes());
    bytes.extend_from_slice(h.as_bytes());
    for v in [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.npy");
    std::fs::write(&path, bytes).unwrap();
    assert_eq!(read_npy_f64(&path).unwrap().data, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
}

#[test]
fn bad_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.npy");
    std::fs::write(&junk, b"not numpy at all").unwrap();
    let err = read_npy_f64(&junk).unwrap_err();
    assert!(matches!(err, NpyError::Format { .. }) && err.to_string().contains("junk.npy"), "{err}");
    let missing = dir.path().join("missing.npy");
    assert!(matches!(read_npy_f64(&missing), Err(NpyError::Io { .. })));
    assert!(matches!(write_npy_f64(&dir.path().join("x.npy"), &[2, 2], &[1.0]), Err(NpyError::Invalid { .. })));
}

#[test]
fn reads_and_is_read_by_real_numpy() {
    let py = crate::test_support::numpy_python();
    let dir = tempfile::tempdir().unwrap();
    let theirs = dir.path().join("theirs.npy");
    let ours = dir.path().join("ours.npy");
    write_matrix3(&ours, &K).unwrap();
    let script = format!(
        "import numpy as np\n\
         np.save({theirs:?}, np.array([[1000.5,0,960.25],[0,998.75,540.5],[0,0,1]], dtype=np.float32))\n\
         np.save({big:?}, np.arange(6, dtype='>f8').reshape(2,3))\n\
         a = np.load({ours:?})\n\
         assert a.dtype == np.float64 and a.shape == (3,3), (a.dtype, a.shape)\n\
         assert a[0,2] == 960.25 and a[1,1] == 998.75 and a[2,2] == 1.0, a\n",
        theirs = theirs.to_str().unwrap(),
        big = dir.path().join("big.npy").to_str().unwrap(),
        ours = ours.to_str().unwrap(),
    );
    let out = Command::new(&py).args(["-c", &script]).output().unwrap();
    assert!(out.status.success(), "numpy failed: {}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(read_matrix3(&theirs).unwrap(), K, "f32 values chosen to be exact");
    let big = read_npy_f64(&dir.path().join("big.npy")).unwrap();
    assert_eq!(big.data, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
}
