//! `tf.train.Example` (tensorflow/core/example/{example,feature}.proto) as `prost` derive structs: no protoc,
//! no hand-written wire parser. Typed getters return errors that name the key.

use std::collections::HashMap;

use prost::Message;

#[derive(Clone, PartialEq, Message)]
pub struct Example {
    #[prost(message, optional, tag = "1")]
    pub features: Option<Features>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Features {
    #[prost(map = "string, message", tag = "1")]
    pub feature: HashMap<String, Feature>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Feature {
    #[prost(oneof = "Kind", tags = "1, 2, 3")]
    pub kind: Option<Kind>,
}

#[derive(Clone, PartialEq, prost::Oneof)]
pub enum Kind {
    #[prost(message, tag = "1")]
    BytesList(BytesList),
    #[prost(message, tag = "2")]
    FloatList(FloatList),
    #[prost(message, tag = "3")]
    Int64List(Int64List),
}

#[derive(Clone, PartialEq, Message)]
pub struct BytesList {
    #[prost(bytes = "vec", repeated, tag = "1")]
    pub value: Vec<Vec<u8>>,
}

#[derive(Clone, PartialEq, Message)]
pub struct FloatList {
    #[prost(float, repeated, packed = "true", tag = "1")]
    pub value: Vec<f32>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Int64List {
    #[prost(int64, repeated, packed = "true", tag = "1")]
    pub value: Vec<i64>,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FeatureError {
    #[error("not a tf.train.Example: {0}")]
    Decode(String),
    #[error("missing feature `{0}`")]
    Missing(String),
    #[error("feature `{key}`: expected {expected}, found {found}")]
    WrongType { key: String, expected: &'static str, found: &'static str },
    #[error("feature `{key}`: expected {expected} values, found {found}")]
    WrongLength { key: String, expected: String, found: usize },
    #[error("feature `{key}`: {reason}")]
    Invalid { key: String, reason: String },
}

impl FeatureError {
    /// The key the error is about (`""` for a record that is not an Example at all).
    pub fn key(&self) -> &str {
        match self {
            FeatureError::Decode(_) => "",
            FeatureError::Missing(key) => key,
            FeatureError::WrongType { key, .. }
            | FeatureError::WrongLength { key, .. }
            | FeatureError::Invalid { key, .. } => key,
        }
    }
}

fn kind_name(kind: &Option<Kind>) -> &'static str {
    match kind {
        Some(Kind::BytesList(_)) => "bytes_list",
        Some(Kind::FloatList(_)) => "float_list",
        Some(Kind::Int64List(_)) => "int64_list",
        None => "an empty feature",
    }
}

impl Example {
    pub fn decode_bytes(bytes: &[u8]) -> Result<Self, FeatureError> {
        <Self as Message>::decode(bytes).map_err(|e| FeatureError::Decode(e.to_string()))
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        self.encode_to_vec()
    }

    fn get(&self, key: &str) -> Result<&Feature, FeatureError> {
        self.features.as_ref().and_then(|f| f.feature.get(key)).ok_or_else(|| FeatureError::Missing(key.to_string()))
    }

    pub fn has(&self, key: &str) -> bool {
        self.get(key).is_ok()
    }

    pub fn bytes_list(&self, key: &str) -> Result<&[Vec<u8>], FeatureError> {
        match &self.get(key)?.kind {
            Some(Kind::BytesList(l)) => Ok(&l.value),
            other => Err(FeatureError::WrongType { key: key.into(), expected: "bytes_list", found: kind_name(other) }),
        }
    }

    pub fn float_list(&self, key: &str) -> Result<&[f32], FeatureError> {
        match &self.get(key)?.kind {
            Some(Kind::FloatList(l)) => Ok(&l.value),
            other => Err(FeatureError::WrongType { key: key.into(), expected: "float_list", found: kind_name(other) }),
        }
    }

    pub fn int64_list(&self, key: &str) -> Result<&[i64], FeatureError> {
        match &self.get(key)?.kind {
            Some(Kind::Int64List(l)) => Ok(&l.value),
            other => Err(FeatureError::WrongType { key: key.into(), expected: "int64_list", found: kind_name(other) }),
        }
    }

    /// A float list of exactly `steps × width` values, as rows of `width`.
    pub fn float_rows(&self, key: &str, width: usize, steps: usize) -> Result<Vec<Vec<f64>>, FeatureError> {
        let values = self.float_list(key)?;
        if values.len() != width * steps {
            return Err(FeatureError::WrongLength {
                key: key.into(),
                expected: format!("{steps} steps × {width} = {}", width * steps),
                found: values.len(),
            });
        }
        Ok(values.chunks(width.max(1)).map(|row| row.iter().map(|&v| v as f64).collect()).collect())
    }

    /// One UTF-8 string (the first of a bytes list, e.g. a per-step text that repeats).
    pub fn string(&self, key: &str, index: usize) -> Result<String, FeatureError> {
        let list = self.bytes_list(key)?;
        let bytes = list.get(index).ok_or_else(|| FeatureError::WrongLength {
            key: key.into(),
            expected: format!("at least {}", index + 1),
            found: list.len(),
        })?;
        String::from_utf8(bytes.clone())
            .map_err(|_| FeatureError::Invalid { key: key.into(), reason: "not UTF-8".into() })
    }

    pub fn insert(&mut self, key: &str, kind: Kind) {
        self.features
            .get_or_insert_with(Features::default)
            .feature
            .insert(key.to_string(), Feature { kind: Some(kind) });
    }

    pub fn put_bytes(&mut self, key: &str, value: Vec<Vec<u8>>) {
        self.insert(key, Kind::BytesList(BytesList { value }));
    }

    pub fn put_floats(&mut self, key: &str, value: impl IntoIterator<Item = f64>) {
        self.insert(key, Kind::FloatList(FloatList { value: value.into_iter().map(|v| v as f32).collect() }));
    }

    pub fn put_int64s(&mut self, key: &str, value: Vec<i64>) {
        self.insert(key, Kind::Int64List(Int64List { value }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_typed_errors() {
        let mut ex = Example::default();
        ex.put_bytes("text", vec![b"pick up the cup".to_vec()]);
        ex.put_floats("pos", [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        ex.put_int64s("flag", vec![1, 0]);
        let back = Example::decode_bytes(&ex.to_bytes()).unwrap();
        assert_eq!(back, ex);
        assert_eq!(back.string("text", 0).unwrap(), "pick up the cup");
        assert_eq!(back.float_rows("pos", 3, 2).unwrap()[1], vec![4.0, 5.0, 6.0]);
        assert_eq!(back.int64_list("flag").unwrap(), &[1, 0]);
        assert_eq!(back.float_list("nope").unwrap_err().to_string(), "missing feature `nope`");
        let e = back.float_list("text").unwrap_err().to_string();
        assert_eq!(e, "feature `text`: expected float_list, found bytes_list");
        assert!(back.float_rows("pos", 7, 1).unwrap_err().to_string().contains("expected 1 steps × 7 = 7"));
    }

    #[test]
    fn known_wire_bytes_decode() {
        // Example{features{feature{"a": int64_list{7}}}} written by hand from the proto wire format, so the
        // derive's tags are checked against TensorFlow's, not only against themselves.
        let int64_list = [0x0a, 0x01, 0x07]; // field 1 packed, len 1, value 7
        let feature = [&[0x1a, int64_list.len() as u8][..], &int64_list].concat(); // field 3 = int64_list
        let entry = [&[0x0a, 0x01, b'a', 0x12, feature.len() as u8][..], &feature].concat(); // key=1, value=2
        let features = [&[0x0a, entry.len() as u8][..], &entry].concat(); // map entry, field 1
        let example = [&[0x0a, features.len() as u8][..], &features].concat(); // Example.features = 1
        let ex = Example::decode_bytes(&example).unwrap();
        assert_eq!(ex.int64_list("a").unwrap(), &[7]);
        assert!(Example::decode_bytes(&[0x0a, 0x05, 0x01]).is_err());
    }
}
