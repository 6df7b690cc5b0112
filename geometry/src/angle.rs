//! The angle between two 2D directions (image axes or any plane), in degrees, 0–180.

/// Angle (deg) between `a` and `b`; neither needs to be unit length. NaN when either is zero.
pub fn angle_deg(a: [f32; 2], b: [f32; 2]) -> f32 {
    angle_deg_f64(a.map(f64::from), b.map(f64::from)) as f32
}

/// [`angle_deg`] in f64.
pub fn angle_deg_f64(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (na, nb) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
    ((a[0] * b[0] + a[1] * b[1]) / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_angles_and_opposites() {
        assert!((angle_deg([1.0, 0.0], [0.0, 3.0]) - 90.0).abs() < 1e-5);
        assert!((angle_deg_f64([2.0, 2.0], [-1.0, -1.0]) - 180.0).abs() < 1e-5);
        assert!(angle_deg([1.0, 1e-4], [1.0, 0.0]) < 0.01);
        assert!(angle_deg([0.0, 0.0], [1.0, 0.0]).is_nan());
    }
}
