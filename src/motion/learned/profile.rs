//! Time-scaling profiles for point-to-point motions.

/// The minimum-jerk profile s(u) = 10u^3 - 15u^4 + 6u^5 on u in [0, 1] (clamped outside): from
/// rest to rest with zero velocity and acceleration at both ends (Flash and Hogan, 1985).
pub fn min_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_jerk_goes_from_rest_to_rest() {
        assert_eq!(min_jerk(0.0), 0.0);
        assert_eq!(min_jerk(1.0), 1.0);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-12);
        let h = 1e-6;
        assert!(((min_jerk(h) - min_jerk(0.0)) / h).abs() < 1e-6);
        assert!(((min_jerk(1.0) - min_jerk(1.0 - h)) / h).abs() < 1e-6);
    }
}
