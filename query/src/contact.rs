//! Where the query's contact comes from: the top-1 reference's transfer alone, or a vote over the transfers of
//! the top-K references (one wrong top-1 — a microwave crop for a drawer, a panel corner for a handle — is
//! outvoted when the others agree).

use serde::{Deserialize, Serialize};

/// How the contact is chosen among the references' transfers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactMode {
    /// The top-1 reference's transfer (the paper's rule).
    #[default]
    Top1,
    /// Every one of the K references transfers its contact; the best-supported point wins.
    Vote,
}

/// One reference's contact transferred into the query crop (crop px) with its match cosine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub px: [f32; 2],
    pub cosine: f32,
}

/// The vote's outcome: the chosen point (crop px) and the candidates that agreed with it.
#[derive(Debug, Clone, PartialEq)]
pub struct Vote {
    pub px: [f32; 2],
    /// Indices (retrieval order) of the candidates within the radius of the winner, the winner first.
    pub supporters: Vec<usize>,
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Each candidate's support is the summed cosine (clamped at 0) of the candidates within `radius_px` of it,
/// itself included; the best-supported one wins, ties going to the better-retrieved one. The answer is the
/// cosine-weighted mean of the winner's supporters: they agree to within the radius, so the mean stays on the
/// part they agree on. `None` when there are no candidates.
pub fn vote(candidates: &[Candidate], radius_px: f32) -> Option<Vote> {
    let w = |c: &Candidate| c.cosine.max(0.0);
    let support =
        |i: usize| -> f32 { candidates.iter().filter(|c| dist(c.px, candidates[i].px) <= radius_px).map(w).sum() };
    let mut best: Option<(usize, f32)> = None;
    for i in 0..candidates.len() {
        let s = support(i);
        // Strictly greater: an equal support keeps the earlier (better-retrieved) candidate.
        if best.is_none_or(|(_, b)| s > b) {
            best = Some((i, s));
        }
    }
    let (win, _) = best?;
    let mut supporters = vec![win];
    supporters
        .extend((0..candidates.len()).filter(|&j| j != win && dist(candidates[j].px, candidates[win].px) <= radius_px));
    let total: f32 = supporters.iter().map(|&j| w(&candidates[j])).sum();
    let px = if total > 0.0 {
        let mut p = [0.0f32; 2];
        for &j in &supporters {
            let c = &candidates[j];
            p[0] += c.px[0] * w(c) / total;
            p[1] += c.px[1] * w(c) / total;
        }
        p
    } else {
        candidates[win].px
    };
    Some(Vote { px, supporters })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(x: f32, y: f32, cosine: f32) -> Candidate {
        Candidate { px: [x, y], cosine }
    }

    #[test]
    fn two_agreeing_references_outvote_a_stronger_top1() {
        let v = vote(&[c(10.0, 10.0, 0.9), c(50.0, 40.0, 0.6), c(52.0, 42.0, 0.6)], 8.0).unwrap();
        assert_eq!(v.supporters, vec![1, 2]);
        assert!((v.px[0] - 51.0).abs() < 1e-4 && (v.px[1] - 41.0).abs() < 1e-4, "{:?}", v.px);
    }

    #[test]
    fn disagreement_keeps_the_top1_and_one_candidate_is_itself() {
        let v = vote(&[c(10.0, 10.0, 0.5), c(50.0, 40.0, 0.5), c(90.0, 5.0, 0.5)], 8.0).unwrap();
        assert_eq!((v.px, v.supporters), ([10.0, 10.0], vec![0]));
        assert_eq!(vote(&[c(3.0, 4.0, 0.7)], 8.0).unwrap().px, [3.0, 4.0]);
        assert!(vote(&[], 8.0).is_none());
    }

    #[test]
    fn negative_cosines_carry_no_weight() {
        let v = vote(&[c(10.0, 10.0, 0.4), c(60.0, 60.0, -0.9), c(61.0, 61.0, -0.9)], 8.0).unwrap();
        assert_eq!(v.supporters, vec![0]);
        // All without weight: the top-1's own point.
        let v = vote(&[c(10.0, 10.0, -0.1), c(12.0, 10.0, -0.2)], 8.0).unwrap();
        assert_eq!(v.px, [10.0, 10.0]);
    }
}
