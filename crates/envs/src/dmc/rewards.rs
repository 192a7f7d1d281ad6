//! dm_control's reward toolkit (`dm_control/utils/rewards.py`), reproduced exactly.

/// The shape of the fall-off outside the bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sigmoid {
    Gaussian,
    Hyperbolic,
    LongTail,
    Reciprocal,
    Cosine,
    Linear,
    Quadratic,
    TanhSquared,
}

/// dm_control's default `value_at_margin`.
pub const DEFAULT_VALUE_AT_MARGIN: f64 = 0.1;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ToleranceError {
    #[error("lower bound {lower} must be <= upper bound {upper}")]
    BoundsOrder { lower: f64, upper: f64 },
    #[error("margin must be non-negative, got {0}")]
    NegativeMargin(f64),
    #[error("value_at_margin must be in [0, 1) for {sigmoid:?}, got {value}")]
    ValueNotInHalfOpen { sigmoid: Sigmoid, value: f64 },
    #[error("value_at_margin must be strictly between 0 and 1 for {sigmoid:?}, got {value}")]
    ValueNotInOpen { sigmoid: Sigmoid, value: f64 },
}

/// `f(d)` with `f(0) = 1` and `f(1) = value_at_1`; `d` is the distance in margins.
pub fn sigmoid(d: f64, value_at_1: f64, kind: Sigmoid) -> Result<f64, ToleranceError> {
    match kind {
        Sigmoid::Cosine | Sigmoid::Linear | Sigmoid::Quadratic => {
            if !(0.0..1.0).contains(&value_at_1) {
                return Err(ToleranceError::ValueNotInHalfOpen {
                    sigmoid: kind,
                    value: value_at_1,
                });
            }
        }
        _ => {
            if !(value_at_1 > 0.0 && value_at_1 < 1.0) {
                return Err(ToleranceError::ValueNotInOpen {
                    sigmoid: kind,
                    value: value_at_1,
                });
            }
        }
    }
    let v = value_at_1;
    Ok(match kind {
        Sigmoid::Gaussian => {
            let scale = (-2.0 * v.ln()).sqrt();
            (-0.5 * (d * scale).powi(2)).exp()
        }
        Sigmoid::Hyperbolic => {
            let scale = (1.0 / v).acosh();
            1.0 / (d * scale).cosh()
        }
        Sigmoid::LongTail => {
            let scale = (1.0 / v - 1.0).sqrt();
            1.0 / ((d * scale).powi(2) + 1.0)
        }
        Sigmoid::Reciprocal => {
            let scale = 1.0 / v - 1.0;
            1.0 / (d.abs() * scale + 1.0)
        }
        Sigmoid::Cosine => {
            let scale = (2.0 * v - 1.0).acos() / std::f64::consts::PI;
            let x = d * scale;
            if x.abs() < 1.0 {
                (1.0 + (std::f64::consts::PI * x).cos()) / 2.0
            } else {
                0.0
            }
        }
        Sigmoid::Linear => {
            let x = d * (1.0 - v);
            if x.abs() < 1.0 {
                1.0 - x
            } else {
                0.0
            }
        }
        Sigmoid::Quadratic => {
            let x = d * (1.0 - v).sqrt();
            if x.abs() < 1.0 {
                1.0 - x * x
            } else {
                0.0
            }
        }
        Sigmoid::TanhSquared => {
            let scale = (1.0 - v).sqrt().atanh();
            1.0 - (d * scale).tanh().powi(2)
        }
    })
}

/// 1 when `x` lies in `bounds`, falling off over `margin` by `sigmoid` outside them.
pub fn tolerance(
    x: f64,
    bounds: (f64, f64),
    margin: f64,
    kind: Sigmoid,
    value_at_margin: f64,
) -> Result<f64, ToleranceError> {
    let (lower, upper) = bounds;
    if lower > upper {
        return Err(ToleranceError::BoundsOrder { lower, upper });
    }
    if margin < 0.0 {
        return Err(ToleranceError::NegativeMargin(margin));
    }
    let in_bounds = lower <= x && x <= upper;
    if margin == 0.0 {
        return Ok(if in_bounds { 1.0 } else { 0.0 });
    }
    // dm_control evaluates the sigmoid (and so validates its argument) even in bounds.
    let d = if x < lower { lower - x } else { x - upper } / margin;
    let value = sigmoid(d, value_at_margin, kind)?;
    Ok(if in_bounds { 1.0 } else { value })
}

/// [`tolerance`] for the constant arguments written in task code.
///
/// # Panics
/// If the arguments are invalid, which is a bug in the task definition.
pub fn tol(x: f64, bounds: (f64, f64), margin: f64, kind: Sigmoid, value_at_margin: f64) -> f64 {
    tolerance(x, bounds, margin, kind, value_at_margin)
        .unwrap_or_else(|e| panic!("invalid tolerance arguments in task code: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Sigmoid; 8] = [
        Sigmoid::Gaussian,
        Sigmoid::Hyperbolic,
        Sigmoid::LongTail,
        Sigmoid::Reciprocal,
        Sigmoid::Cosine,
        Sigmoid::Linear,
        Sigmoid::Quadratic,
        Sigmoid::TanhSquared,
    ];

    #[test]
    fn one_inside_bounds_including_edges() {
        for s in ALL {
            for x in [-1.0, 0.0, 2.0] {
                assert_eq!(tol(x, (-1.0, 2.0), 0.5, s, 0.1), 1.0, "{s:?} at {x}");
            }
        }
    }

    #[test]
    fn value_at_margin_is_hit_exactly_one_margin_out() {
        for s in ALL {
            for v in [0.1, 0.5, 0.9] {
                let below = tol(-1.0 - 0.5, (-1.0, 2.0), 0.5, s, v);
                let above = tol(2.0 + 0.5, (-1.0, 2.0), 0.5, s, v);
                assert!((below - v).abs() < 1e-12, "{s:?} v={v}: {below}");
                assert!((above - v).abs() < 1e-12, "{s:?} v={v}: {above}");
            }
        }
    }

    #[test]
    fn zero_margin_is_a_step() {
        assert_eq!(tol(0.5, (0.0, 1.0), 0.0, Sigmoid::Gaussian, 0.1), 1.0);
        assert_eq!(
            tol(1.0 + 1e-12, (0.0, 1.0), 0.0, Sigmoid::Gaussian, 0.1),
            0.0
        );
    }

    #[test]
    fn bounded_sigmoids_reach_zero_and_others_decay() {
        // linear with value 0 reaches 0 at one margin and stays there.
        assert_eq!(tol(2.0, (0.0, 0.0), 1.0, Sigmoid::Linear, 0.0), 0.0);
        assert_eq!(tol(5.0, (0.0, 0.0), 1.0, Sigmoid::Quadratic, 0.0), 0.0);
        assert_eq!(tol(5.0, (0.0, 0.0), 1.0, Sigmoid::Cosine, 0.0), 0.0);
        assert!((tol(0.5, (0.0, 0.0), 1.0, Sigmoid::Quadratic, 0.0) - 0.75).abs() < 1e-15);
        // Known closed forms at d = 2 with v = 0.1.
        let g = tol(2.0, (0.0, 0.0), 1.0, Sigmoid::Gaussian, 0.1);
        assert!((g - 0.1f64.powi(4)).abs() < 1e-15, "gaussian {g}");
        let r = tol(2.0, (0.0, 0.0), 1.0, Sigmoid::Reciprocal, 0.1);
        assert!((r - 1.0 / 19.0).abs() < 1e-15, "reciprocal {r}");
        let l = tol(-2.0, (0.0, 0.0), 1.0, Sigmoid::LongTail, 0.1);
        assert!((l - 1.0 / 37.0).abs() < 1e-15, "long tail {l}");
    }

    #[test]
    fn invalid_arguments_are_rejected() {
        assert!(matches!(
            tolerance(0.0, (1.0, 0.0), 1.0, Sigmoid::Gaussian, 0.1),
            Err(ToleranceError::BoundsOrder { .. })
        ));
        assert!(matches!(
            tolerance(0.0, (0.0, 1.0), -1.0, Sigmoid::Gaussian, 0.1),
            Err(ToleranceError::NegativeMargin(_))
        ));
        for s in [
            Sigmoid::Gaussian,
            Sigmoid::Hyperbolic,
            Sigmoid::LongTail,
            Sigmoid::Reciprocal,
            Sigmoid::TanhSquared,
        ] {
            for v in [0.0, 1.0, -0.5, 1.5] {
                assert!(
                    matches!(
                        tolerance(3.0, (0.0, 1.0), 1.0, s, v),
                        Err(ToleranceError::ValueNotInOpen { .. })
                    ),
                    "{s:?} {v}"
                );
            }
        }
        for s in [Sigmoid::Cosine, Sigmoid::Linear, Sigmoid::Quadratic] {
            assert!(tolerance(3.0, (0.0, 1.0), 1.0, s, 0.0).is_ok());
            for v in [1.0, -0.1] {
                assert!(
                    matches!(
                        tolerance(3.0, (0.0, 1.0), 1.0, s, v),
                        Err(ToleranceError::ValueNotInHalfOpen { .. })
                    ),
                    "{s:?} {v}"
                );
            }
        }
    }
}
