//! The affordance direction `a`: the dominant orientation of the post-contact 2D path as a unit vector in
//! image axes (x right, y down). This is the one fit raap has: ingest (memory directions), the simulator's
//! ground truth, the RAM-style baseline and the executor all call [`fit_direction`] or
//! [`dominant_direction`].
//!
//! **Orientation rule** (time order): the axis points from the mean position (along the axis) of the first
//! quarter of the inliers to that of the last quarter; an out-and-back path, whose two means coincide, points
//! towards the inlier farthest from the first one.
//!
//! A total-least-squares fit (PCA), not `y = m·x`, so vertical paths work. Outliers (tracking glitches,
//! a projected gripper jumping) are removed first by RANSAC over point pairs: every pair defines a line, the
//! line with the largest consensus (ties: smallest squared residual) wins, then PCA runs on its inliers
//! and the inliers are re-chosen against the PCA line once more.

/// Limits of a usable trajectory; see [`fit_direction`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionParams {
    /// Fewer points than this: rejected (`too_few_points`).
    pub min_points: usize,
    /// The farthest point from the contact closer than this (px): rejected (`too_short`).
    pub min_extent_px: f32,
    /// Inlier band half-width: `max(inlier_px, inlier_frac × extent)` px from the line.
    pub inlier_px: f32,
    pub inlier_frac: f32,
    /// The best line must explain at least this share of the points, else no dominant line (`ill_conditioned`).
    pub min_inlier_share: f32,
    /// Minor/major eigenvalue ratio of the inliers' covariance above this: no dominant orientation
    /// (`ill_conditioned`). 1 is a blob or circle, 0 a perfect line.
    pub max_eigen_ratio: f64,
    /// Point pairs tried by RANSAC; paths with fewer pairs than this try every pair.
    pub max_pairs: usize,
}

impl Default for DirectionParams {
    fn default() -> Self {
        Self {
            min_points: 3,
            min_extent_px: 5.0,
            inlier_px: 2.0,
            inlier_frac: 0.05,
            min_inlier_share: 0.5,
            max_eigen_ratio: 0.3,
            max_pairs: 2000,
        }
    }
}

/// A fitted direction and how well the path supported it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionFit {
    /// Unit vector, image axes.
    pub direction: [f32; 2],
    pub inliers: usize,
    pub points: usize,
    /// Largest distance of a point from the contact (the first point), px.
    pub extent_px: f32,
    /// Minor/major eigenvalue ratio of the inliers' covariance.
    pub eigen_ratio: f64,
}

/// Why a trajectory gives no direction. [`DirectionReject::kind`] is the counted reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DirectionReject {
    #[error("{n} points, need at least {min}")]
    TooFewPoints { n: usize, min: usize },
    #[error("non-finite point {value:?} at index {index}")]
    NonFinite { index: usize, value: [f32; 2] },
    #[error("every point equals the contact: no motion")]
    NoMotion,
    #[error("path extent {extent_px:.2} px is below {min_px} px")]
    TooShort { extent_px: f32, min_px: f32 },
    #[error("no dominant orientation: {detail}")]
    IllConditioned { detail: String },
}

impl DirectionReject {
    /// Stable short name for counting rejects.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::TooFewPoints { .. } => "too_few_points",
            Self::NonFinite { .. } => "non_finite",
            Self::NoMotion => "no_motion",
            Self::TooShort { .. } => "too_short",
            Self::IllConditioned { .. } => "ill_conditioned",
        }
    }
}

/// Fits the dominant post-contact direction of `trajectory_px` (time order, first point = contact).
pub fn fit_direction(trajectory_px: &[[f32; 2]], p: &DirectionParams) -> Result<DirectionFit, DirectionReject> {
    let n = trajectory_px.len();
    if n < p.min_points.max(2) {
        return Err(DirectionReject::TooFewPoints { n, min: p.min_points.max(2) });
    }
    if let Some(index) = trajectory_px.iter().position(|q| !(q[0].is_finite() && q[1].is_finite())) {
        return Err(DirectionReject::NonFinite { index, value: trajectory_px[index] });
    }
    let pts: Vec<[f64; 2]> = trajectory_px.iter().map(|q| [f64::from(q[0]), f64::from(q[1])]).collect();
    let c = pts[0];
    let extent = pts.iter().map(|q| (q[0] - c[0]).hypot(q[1] - c[1])).fold(0.0, f64::max);
    if extent == 0.0 {
        return Err(DirectionReject::NoMotion);
    }
    if extent < f64::from(p.min_extent_px) {
        return Err(DirectionReject::TooShort { extent_px: extent as f32, min_px: p.min_extent_px });
    }
    let band = f64::from(p.inlier_px).max(f64::from(p.inlier_frac) * extent);

    let (mut point, mut axis) = ransac_line(&pts, band, p.max_pairs);
    let mut inliers = inliers_of(&pts, point, axis, band);
    let mut ratio = 1.0;
    for _ in 0..2 {
        let sel: Vec<[f64; 2]> = inliers.iter().map(|&i| pts[i]).collect();
        let (mean, major, r) = pca(&sel);
        (point, axis, ratio) = (mean, major, r);
        inliers = inliers_of(&pts, point, axis, band);
    }
    let share = inliers.len() as f64 / n as f64;
    if inliers.len() < p.min_points.max(2) || share < f64::from(p.min_inlier_share) {
        return Err(DirectionReject::IllConditioned {
            detail: format!(
                "best line explains {} of {n} points ({:.0}%, need {:.0}%)",
                inliers.len(),
                share * 100.0,
                p.min_inlier_share * 100.0
            ),
        });
    }
    if ratio > p.max_eigen_ratio {
        return Err(DirectionReject::IllConditioned {
            detail: format!("eigenvalue ratio {ratio:.3} above {}", p.max_eigen_ratio),
        });
    }
    let axis = orient_by_time(&pts, &inliers, point, axis);
    let norm = axis[0].hypot(axis[1]);
    Ok(DirectionFit {
        direction: [(axis[0] / norm) as f32, (axis[1] / norm) as f32],
        inliers: inliers.len(),
        points: n,
        extent_px: extent as f32,
        eigen_ratio: ratio,
    })
}

/// The dominant direction of any path (planned ground-truth paths, transferred points): [`fit_direction`]
/// with its outlier removal and orientation rule, needing only two points and `min_extent_px` of extent and
/// never refusing a curved path (a door's arc) as ill-conditioned. `None` when the path is shorter.
pub fn dominant_direction(points_px: &[[f64; 2]], min_extent_px: f64) -> Option<[f64; 2]> {
    let pts: Vec<[f32; 2]> = points_px.iter().map(|p| [p[0] as f32, p[1] as f32]).collect();
    let params = DirectionParams {
        min_points: 2,
        min_extent_px: min_extent_px as f32,
        min_inlier_share: 0.0,
        max_eigen_ratio: f64::INFINITY,
        ..DirectionParams::default()
    };
    fit_direction(&pts, &params).ok().map(|f| f.direction.map(f64::from))
}

/// The line (a point on it, unit axis) through the pair of points with the best consensus.
fn ransac_line(pts: &[[f64; 2]], band: f64, max_pairs: usize) -> ([f64; 2], [f64; 2]) {
    let n = pts.len();
    let all_pairs = n * (n - 1) / 2;
    let mut best: Option<(usize, f64, [f64; 2], [f64; 2])> = None;
    let mut consider = |i: usize, j: usize| {
        let (a, b) = (pts[i], pts[j]);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len = d[0].hypot(d[1]);
        if len < 1e-9 {
            return;
        }
        let axis = [d[0] / len, d[1] / len];
        let (mut count, mut sse) = (0, 0.0);
        for q in pts {
            let r = perp(q, a, axis);
            if r <= band {
                count += 1;
                sse += r * r;
            }
        }
        let better = match best {
            None => true,
            Some((bc, bs, ..)) => count > bc || (count == bc && sse < bs),
        };
        if better {
            best = Some((count, sse, a, axis));
        }
    };
    if all_pairs <= max_pairs {
        for i in 0..n {
            for j in i + 1..n {
                consider(i, j);
            }
        }
    } else {
        // Deterministic pseudo-random pairs (splitmix64), so a re-run fits the same direction.
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15 ^ n as u64;
        let mut next = || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) % n as u64) as usize
        };
        for _ in 0..max_pairs {
            let (i, j) = (next(), next());
            if i != j {
                consider(i, j);
            }
        }
        // The chord from first to last point is a strong candidate on smooth paths; always try it.
        consider(0, n - 1);
    }
    // `extent > 0` guarantees two distinct points, so some pair was considered.
    let (_, _, a, axis) = best.expect("at least two distinct points");
    (a, axis)
}

fn perp(q: &[f64; 2], a: [f64; 2], axis: [f64; 2]) -> f64 {
    ((q[0] - a[0]) * axis[1] - (q[1] - a[1]) * axis[0]).abs()
}

fn inliers_of(pts: &[[f64; 2]], a: [f64; 2], axis: [f64; 2], band: f64) -> Vec<usize> {
    (0..pts.len()).filter(|&i| perp(&pts[i], a, axis) <= band).collect()
}

/// Mean, major axis (unit) and minor/major eigenvalue ratio of the points' covariance.
fn pca(pts: &[[f64; 2]]) -> ([f64; 2], [f64; 2], f64) {
    let n = pts.len() as f64;
    let mx = pts.iter().map(|q| q[0]).sum::<f64>() / n;
    let my = pts.iter().map(|q| q[1]).sum::<f64>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for q in pts {
        let (dx, dy) = (q[0] - mx, q[1] - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // Closed-form eigen-decomposition of the symmetric 2×2 [[sxx, sxy], [sxy, syy]].
    let tr = sxx + syy;
    let disc = ((sxx - syy) * (sxx - syy) / 4.0 + sxy * sxy).sqrt();
    let (l1, l2) = (tr / 2.0 + disc, tr / 2.0 - disc);
    // atan2 form of the major axis angle is stable for vertical and horizontal lines alike.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let ratio = if l1 > 0.0 { (l2 / l1).max(0.0) } else { 1.0 };
    ([mx, my], [theta.cos(), theta.sin()], ratio)
}

/// Flips `axis` so it points from the first inliers towards the last (time order).
fn orient_by_time(pts: &[[f64; 2]], inliers: &[usize], a: [f64; 2], axis: [f64; 2]) -> [f64; 2] {
    let proj = |i: usize| (pts[i][0] - a[0]) * axis[0] + (pts[i][1] - a[1]) * axis[1];
    let k = (inliers.len() / 4).max(1);
    let mean = |ix: &[usize]| ix.iter().map(|&i| proj(i)).sum::<f64>() / ix.len() as f64;
    let mut delta = mean(&inliers[inliers.len() - k..]) - mean(&inliers[..k]);
    if delta.abs() < 1e-9 {
        // Out-and-back path: point towards the inlier farthest along the axis from the contact side.
        let start = proj(inliers[0]);
        delta = inliers.iter().map(|&i| proj(i) - start).fold(0.0, |m: f64, d| if d.abs() > m.abs() { d } else { m });
    }
    if delta < 0.0 { [-axis[0], -axis[1]] } else { axis }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(angle_deg: f32, n: usize, step: f32) -> Vec<[f32; 2]> {
        let (s, c) = angle_deg.to_radians().sin_cos();
        (0..n).map(|i| [100.0 + c * step * i as f32, 80.0 + s * step * i as f32]).collect()
    }

    fn angle_between(d: [f32; 2], angle_deg: f32) -> f32 {
        let got = d[1].atan2(d[0]).to_degrees();
        let diff = (got - angle_deg).rem_euclid(360.0);
        diff.min(360.0 - diff)
    }

    /// Tiny deterministic noise in [-1, 1).
    fn noise(i: usize, salt: u64) -> f32 {
        let mut z = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ salt;
        z = (z ^ (z >> 31)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        ((z >> 40) as f32 / (1u64 << 23) as f32) - 1.0
    }

    #[test]
    fn known_angles_exact() {
        let p = DirectionParams::default();
        for angle in [0.0, 30.0, 45.0, 90.0, 135.0, 180.0, -90.0, -60.0, 200.0] {
            let fit = fit_direction(&line(angle, 20, 3.0), &p).unwrap();
            assert!(angle_between(fit.direction, angle) < 1e-3, "{angle}: {:?}", fit.direction);
            assert!((fit.direction[0].hypot(fit.direction[1]) - 1.0).abs() < 1e-6);
            assert_eq!(fit.inliers, 20);
        }
    }

    #[test]
    fn vertical_paths_both_ways() {
        let p = DirectionParams::default();
        let down: Vec<[f32; 2]> = (0..15).map(|i| [50.0, 10.0 + 4.0 * i as f32]).collect();
        let fit = fit_direction(&down, &p).unwrap();
        assert!((fit.direction[0]).abs() < 1e-6 && (fit.direction[1] - 1.0).abs() < 1e-6, "{:?}", fit.direction);
        let up: Vec<[f32; 2]> = down.iter().rev().copied().collect();
        let fit = fit_direction(&up, &p).unwrap();
        assert!((fit.direction[1] + 1.0).abs() < 1e-6, "{:?}", fit.direction);
    }

    #[test]
    fn noisy_paths_with_outliers_within_two_degrees() {
        let p = DirectionParams::default();
        for (k, angle) in [12.0f32, 77.0, 90.0, 161.0, -120.0, 270.0].into_iter().enumerate() {
            let mut traj = line(angle, 40, 4.0);
            for (i, q) in traj.iter_mut().enumerate().skip(1) {
                q[0] += 1.5 * noise(i, k as u64);
                q[1] += 1.5 * noise(i, 77 + k as u64);
            }
            // 20% gross outliers, far off the line.
            for i in (3..40).step_by(5) {
                traj[i][0] += 60.0 * noise(i, 5);
                traj[i][1] += 60.0 + 40.0 * noise(i, 6);
            }
            let fit = fit_direction(&traj, &p).unwrap();
            let err = angle_between(fit.direction, angle);
            assert!(err < 2.0, "angle {angle}: error {err:.2}° ({:?})", fit.direction);
            assert!(fit.inliers >= 30 && fit.inliers < 40, "{} inliers", fit.inliers);
        }
    }

    #[test]
    fn many_points_use_sampled_pairs() {
        let p = DirectionParams { max_pairs: 500, ..Default::default() };
        let mut traj = line(63.0, 300, 0.5);
        for i in (7..300).step_by(7) {
            traj[i][0] -= 40.0;
        }
        let fit = fit_direction(&traj, &p).unwrap();
        assert!(angle_between(fit.direction, 63.0) < 2.0, "{:?}", fit.direction);
        assert_eq!(fit_direction(&traj, &p).unwrap(), fit, "deterministic");
    }

    #[test]
    fn rejects_with_reasons() {
        let p = DirectionParams::default();
        let kind = |t: &[[f32; 2]]| fit_direction(t, &p).unwrap_err().kind();
        assert_eq!(kind(&[[1.0, 2.0], [3.0, 4.0]]), "too_few_points");
        assert_eq!(kind(&[]), "too_few_points");
        assert_eq!(kind(&[[1.0, 2.0], [f32::NAN, 4.0], [5.0, 6.0]]), "non_finite");
        assert_eq!(kind(&[[1.0, 2.0], [3.0, f32::INFINITY], [5.0, 6.0]]), "non_finite");
        assert_eq!(kind(&[[7.0, 7.0]; 10]), "no_motion");
        assert_eq!(kind(&line(30.0, 10, 0.3)), "too_short");
        // A full circle: no orientation dominates.
        let circle: Vec<[f32; 2]> = (0..40)
            .map(|i| {
                let t = i as f32 / 40.0 * std::f32::consts::TAU;
                [100.0 + 30.0 * t.cos(), 100.0 + 30.0 * t.sin()]
            })
            .collect();
        assert_eq!(kind(&circle), "ill_conditioned");
        let msg = fit_direction(&line(0.0, 10, 0.3), &p).unwrap_err().to_string();
        assert!(msg.contains("2.70 px") && msg.contains("5 px"), "{msg}");
    }

    #[test]
    fn dominant_direction_of_clean_curved_and_short_paths() {
        let right: Vec<[f64; 2]> = (0..5).map(|i| [10.0 + 3.0 * i as f64, 20.0 + 1.5 * i as f64]).collect();
        let d = dominant_direction(&right, 1.0).unwrap();
        assert!(crate::angle_deg_f64(d, [2.0, 1.0]) < 1e-4, "{d:?}");
        let back: Vec<[f64; 2]> = right.iter().rev().copied().collect();
        assert!(crate::angle_deg_f64(dominant_direction(&back, 1.0).unwrap(), [-2.0, -1.0]) < 1e-4);
        // A quarter circle (a door handle's arc) still gives a direction, roughly along its chord.
        let arc: Vec<[f64; 2]> = (0..=20)
            .map(|i| {
                let t = i as f64 / 20.0 * std::f64::consts::FRAC_PI_2;
                [100.0 + 50.0 * t.cos(), 100.0 + 50.0 * t.sin()]
            })
            .collect();
        let d = dominant_direction(&arc, 1.0).unwrap();
        assert!(crate::angle_deg_f64(d, [-1.0, 1.0]) < 30.0, "{d:?}");
        assert!(dominant_direction(&[[1.0, 1.0], [1.2, 1.0]], 1.0).is_none(), "shorter than 1 px");
    }

    #[test]
    fn out_and_back_points_to_the_far_end() {
        let p = DirectionParams::default();
        let mut traj: Vec<[f32; 2]> = (0..10).map(|i| [10.0 * i as f32, 5.0]).collect();
        traj.extend((0..10).rev().map(|i| [10.0 * i as f32, 5.0]));
        let fit = fit_direction(&traj, &p).unwrap();
        assert!((fit.direction[0] - 1.0).abs() < 1e-6, "{:?}", fit.direction);
    }
}
