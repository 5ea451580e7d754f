//! Monaghan 2005 (dissertation 5.3; Rep. Prog. Phys. 68:1703, §5.5), a normal-force wall
//! ([`super::normal_force`]).
//!
//! f = (m_w/(m_f + m_w)) Γ(y) χ(x) n with equal masses (factor ½), Γ(y) = (0.02c²/y)·g(q),
//! q = y/h, g = 2/3 (q < 2/3), 2q − 3q²/2 (2/3 ≤ q < 1), (2 − q)²/2 (1 ≤ q < 2) — the shape of
//! the cubic spline's |w′| with its peak flattened — and χ(x) = 1 − |x|/p0 for |x| < p0. The
//! dissertation prints R(y) = β∇W(q) with β = 0.01c, which is not an acceleration; that literal
//! form is [`Monaghan2005Printed`]: R = 0.01c·|∇W(y, h)| (cubic spline, 2D).

use super::normal_force::{self, NormalLaw, Scales};
use super::{Capabilities, WallContext, WallModel, Walls};
use crate::kernel::{CubicSpline, RadialKernel};
use crate::particles::Particles;
use serde::{Deserialize, Serialize};

/// `boundary.model = "monaghan-2005"`: takes no table.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Monaghan2005 {}

/// `boundary.model = "monaghan-2005-printed"`, (5.3) as printed: verification only.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Monaghan2005Printed {}

impl NormalLaw for Monaghan2005 {
    const NAME: &'static str = "monaghan-2005";

    fn reach(s: &Scales) -> f64 {
        2.0 * s.h
    }

    fn magnitude(&self, s: &Scales, y: f64, x: f64, _vn: f64) -> f64 {
        let (p0, h, c) = (s.p0, s.h, s.c);
        let q = y / h;
        if !(q > 0.0 && q < 2.0 && x.abs() < p0) {
            return 0.0;
        }
        let g = if q < 2.0 / 3.0 {
            2.0 / 3.0
        } else if q < 1.0 {
            2.0 * q - 1.5 * q * q
        } else {
            0.5 * (2.0 - q) * (2.0 - q)
        };
        0.5 * 0.02 * c * c / y * g * (1.0 - x.abs() / p0)
    }
}

impl NormalLaw for Monaghan2005Printed {
    const NAME: &'static str = "monaghan-2005-printed";

    fn reach(s: &Scales) -> f64 {
        2.0 * s.h
    }

    fn magnitude(&self, s: &Scales, y: f64, x: f64, _vn: f64) -> f64 {
        if !(y > 0.0 && x.abs() < s.p0) {
            return 0.0;
        }
        0.01 * s.c * CubicSpline.dw_dr(2, y, s.h).abs() * (1.0 - x.abs() / s.p0)
    }
}

impl WallModel for Monaghan2005 {
    const CAPS: Capabilities = Capabilities {
        reference: "(5.3), Monaghan 2005",
        acts_through: "a normal force from wall points",
        ..Capabilities::FORCE
    };

    fn build(&self, ctx: &WallContext<'_>, _parts: &mut Particles<2>) -> crate::Result<Walls> {
        normal_force::walls(*self, ctx)
    }
}

impl WallModel for Monaghan2005Printed {
    const CAPS: Capabilities = Capabilities {
        reference: "(5.3) as printed (verification only)",
        ..Monaghan2005::CAPS
    };

    fn build(&self, ctx: &WallContext<'_>, _parts: &mut Particles<2>) -> crate::Result<Walls> {
        normal_force::walls(*self, ctx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Monaghan 2005 §5.5 evaluated by hand (c = 10, h = 1, p0 = 0.5, equal masses):
    /// ½ (0.02c²/y) g(y/h) (1 − |x|/p0) in the three pieces of g and beyond 2h.
    #[test]
    fn magnitude_is_the_published_law() {
        let s = Scales {
            p0: 0.5,
            h: 1.0,
            c: 10.0,
            beta: 1.0,
        };
        let law = Monaghan2005 {};
        for (y, x, want) in [
            (0.5, 0.0, 4.0 / 3.0),  // q < 2/3: g = 2/3
            (0.8, 0.0, 0.8),        // g = 2q − 3q²/2 = 0.64
            (0.8, 0.25, 0.4),       // χ = ½
            (1.5, 0.0, 1.0 / 12.0), // g = (2 − q)²/2 = 1/8
            (2.5, 0.0, 0.0),        // beyond 2h
            (0.5, 0.6, 0.0),        // beyond p0 along the wall
        ] {
            let got = law.magnitude(&s, y, x, 0.0);
            assert!(
                (got - want).abs() < 1e-13,
                "y = {y}, x = {x}: {got} vs {want}"
            );
        }
        // h = ½, so that q = y/h read wrongly shows: the same three pieces at half the
        // distances, 1/y twice as large, and nothing at y = 1.1 (q = 2.2).
        let s = Scales { h: 0.5, ..s };
        for (y, want) in [(0.25, 8.0 / 3.0), (0.4, 1.6), (0.75, 1.0 / 6.0), (1.1, 0.0)] {
            let got = law.magnitude(&s, y, 0.0, 0.0);
            assert!(
                (got - want).abs() < 1e-13,
                "h = ½, y = {y}: {got} vs {want}"
            );
        }
    }
}
