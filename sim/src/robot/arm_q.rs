//! Joint angles of an arm of either size (6 for the UR5e, 7 for the FR3), `Copy` like the arrays they replace
//! and used as a slice (`q[i]`, `q.iter()`, `q.len()`).

use std::ops::{Deref, DerefMut};

/// The most joints an arm of the benchmark has (the FR3's 7).
pub const MAX_ARM_DOF: usize = 7;

/// Joint angles (rad), one per arm joint in the arm's own order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmQ {
    n: usize,
    q: [f64; MAX_ARM_DOF],
}

impl ArmQ {
    /// # Panics
    /// When `q` has more than [`MAX_ARM_DOF`] values: arm sizes are fixed by the shipped arm specs.
    pub fn from_slice(q: &[f64]) -> Self {
        assert!(q.len() <= MAX_ARM_DOF, "an arm has at most {MAX_ARM_DOF} joints, got {}", q.len());
        let mut out = ArmQ { n: q.len(), q: [0.0; MAX_ARM_DOF] };
        out.q[..q.len()].copy_from_slice(q);
        out
    }

    pub fn zeros(n: usize) -> Self {
        Self::from_slice(&[0.0; MAX_ARM_DOF][..n.min(MAX_ARM_DOF)])
    }

    /// `self + (other − self) s`, joint by joint.
    pub fn lerp(&self, other: &ArmQ, s: f64) -> ArmQ {
        let mut out = *self;
        for (o, (a, b)) in out.iter_mut().zip(self.iter().zip(other.iter())) {
            *o = a + (b - a) * s;
        }
        out
    }

    /// The angles in DROID's 7 joint slots (a 6-joint arm leaves the last one 0).
    pub fn droid_slots(&self) -> [f64; 7] {
        let mut out = [0.0; 7];
        out[..self.n.min(7)].copy_from_slice(&self.q[..self.n.min(7)]);
        out
    }
}

impl Deref for ArmQ {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        &self.q[..self.n]
    }
}

impl DerefMut for ArmQ {
    fn deref_mut(&mut self) -> &mut [f64] {
        &mut self.q[..self.n]
    }
}

impl<'a> IntoIterator for &'a ArmQ {
    type Item = &'a f64;
    type IntoIter = std::slice::Iter<'a, f64>;
    fn into_iter(self) -> Self::IntoIter {
        self[..].iter()
    }
}

impl serde::Serialize for ArmQ {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self[..].serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for ArmQ {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        if v.len() > MAX_ARM_DOF {
            return Err(serde::de::Error::invalid_length(v.len(), &"at most 7 joint angles"));
        }
        Ok(ArmQ::from_slice(&v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn behaves_as_a_slice_of_its_own_length() {
        let a = ArmQ::from_slice(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let b = ArmQ::zeros(6);
        assert_eq!(a.len(), 6);
        assert_eq!(a.lerp(&b, 0.5)[5], 3.0);
        assert_eq!(a.droid_slots(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0.0]);
        let json = serde_json::to_string(&a).unwrap();
        assert_eq!(json, "[1.0,2.0,3.0,4.0,5.0,6.0]");
        assert_eq!(serde_json::from_str::<ArmQ>(&json).unwrap(), a);
        assert!(serde_json::from_str::<ArmQ>("[0,0,0,0,0,0,0,0]").is_err());
    }
}
