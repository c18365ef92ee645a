//! The range checks parameter tables share, with the message naming the key: on the ground
//! floor, so numerics and configuration alike can use them.

/// Every value finite and ≥ 0.
pub fn non_negative(values: &[(&str, f64)]) -> Result<(), String> {
    match values.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        Some((name, v)) => Err(format!("{name} = {v} must be a finite number ≥ 0")),
        None => Ok(()),
    }
}

/// Every value finite and > 0.
pub fn positive(values: &[(&str, f64)]) -> Result<(), String> {
    match values.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        Some((name, v)) => Err(format!("{name} = {v} must be a finite number > 0")),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_bad_value_is_named() {
        assert_eq!(non_negative(&[("a", 0.0), ("b", 1.0)]), Ok(()));
        assert_eq!(non_negative(&[("a", 0.0), ("b", -1.0)]), Err("b = -1 must be a finite number ≥ 0".into()));
        assert_eq!(positive(&[("a", 0.0)]), Err("a = 0 must be a finite number > 0".into()));
        assert_eq!(positive(&[("a", f64::NAN)]), Err("a = NaN must be a finite number > 0".into()));
    }
}
