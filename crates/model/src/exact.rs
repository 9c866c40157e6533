//! Fixed-length lists read exactly: serde's `[T; N]` takes the first `N` elements of a longer
//! TOML array and ignores the rest (JSON refuses them), so `position_m = [0.5, 0, 0.1, 7]` passed.

use serde::{Deserialize, Deserializer, de::Error};

/// A `[T; N]` field that must hold exactly `N` elements (`#[serde(deserialize_with = ...)]`).
pub(crate) fn array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(d: D) -> Result<[T; N], D::Error> {
    let items = Vec::<T>::deserialize(d)?;
    let got = items.len();
    items.try_into().map_err(|_| D::Error::invalid_length(got, &format!("a list of exactly {N} numbers").as_str()))
}

#[cfg(test)]
mod tests {
    #[derive(Debug, serde::Deserialize)]
    struct Point {
        #[serde(deserialize_with = "super::array")]
        p: [f64; 3],
    }

    #[test]
    fn a_list_longer_or_shorter_than_its_length_is_refused_in_toml_and_json() {
        assert_eq!(toml::from_str::<Point>("p = [1, 2, 3]").unwrap().p, [1.0, 2.0, 3.0]);
        for text in ["p = [1, 2, 3, 4]", "p = [1, 2]"] {
            let err = toml::from_str::<Point>(text).unwrap_err().to_string();
            assert!(err.contains("exactly 3"), "{err}");
        }
        let err = serde_json::from_str::<Point>(r#"{"p": [1, 2, 3, 4]}"#).unwrap_err().to_string();
        assert!(err.contains("exactly 3"), "{err}");
    }
}
