//! Monaghan & Kos 2001 (dissertation 5.1–5.2), a normal-force wall ([`super::normal_force`]).
//!
//! f = n R(y) P(x), q = y/(2p0), R(y) = A(1 − q)/√q, P(x) = ½[1 + cos(πx/p0)]. Settled here
//! (SPEC §5): A = (1/h)(0.01c² + βc·|v·n|) with the velocity term only while approaching
//! (v·n < 0) and the 0.01c² term always (a resting particle keeps its support); the cut-offs are
//! |x| < p0 and 0 < q < 1 (so R never turns attractive). The printed form
//! ([`MonaghanKosPrinted`]) keeps A = (1/h)(0.01c + βc v·n), applied only while approaching, P
//! for every x < p0, and R for every q > 0.

use super::normal_force::{self, NormalLaw, Scales};
use super::{Capabilities, WallContext, WallModel, Walls};
use crate::particles::Particles;
use serde::{Deserialize, Serialize};

/// `boundary.model = "monaghan-kos"`: takes no table.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MonaghanKos {}

/// `boundary.model = "monaghan-kos-printed"`, (5.1–5.2) as printed: verification only.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MonaghanKosPrinted {}

fn tangential(x: f64, p0: f64) -> f64 {
    0.5 * (1.0 + (std::f64::consts::PI * x / p0).cos())
}

impl NormalLaw for MonaghanKos {
    const NAME: &'static str = "monaghan-kos";

    fn reach(s: &Scales) -> f64 {
        2.0 * s.p0
    }

    fn magnitude(&self, s: &Scales, y: f64, x: f64, vn: f64) -> f64 {
        let (p0, h, c) = (s.p0, s.h, s.c);
        let q = y / (2.0 * p0);
        if !(q > 0.0 && q < 1.0 && x.abs() < p0) {
            return 0.0;
        }
        let a = (0.01 * c * c + if vn < 0.0 { s.beta * c * vn.abs() } else { 0.0 }) / h;
        a * (1.0 - q) / q.sqrt() * tangential(x, p0)
    }
}

impl NormalLaw for MonaghanKosPrinted {
    const NAME: &'static str = "monaghan-kos-printed";

    /// (5.1–5.2) as printed have no range (no q < 1: past y = 2p0 the factor 1 − q turns the
    /// force into an attraction that never ends); the printed law is evaluated within the
    /// published law's reach, so that it differs from it only in what was misprinted.
    fn reach(s: &Scales) -> f64 {
        2.0 * s.p0
    }

    fn magnitude(&self, s: &Scales, y: f64, x: f64, vn: f64) -> f64 {
        let (p0, h, c) = (s.p0, s.h, s.c);
        let q = y / (2.0 * p0);
        if !(q > 0.0 && x < p0 && vn < 0.0) {
            return 0.0;
        }
        let a = (0.01 * c + s.beta * c * vn) / h;
        a * (1.0 - q) / q.sqrt() * tangential(x, p0)
    }
}

impl WallModel for MonaghanKos {
    const CAPS: Capabilities = Capabilities {
        reference: "(5.1–5.2), Monaghan & Kos 2001",
        acts_through: "a normal force from wall points",
        ..Capabilities::FORCE
    };

    fn build(&self, ctx: &WallContext<'_>, _parts: &mut Particles<2>) -> crate::Result<Walls> {
        normal_force::walls(*self, ctx)
    }
}

impl WallModel for MonaghanKosPrinted {
    const CAPS: Capabilities = Capabilities {
        reference: "(5.1–5.2) as printed (verification only)",
        ..MonaghanKos::CAPS
    };

    fn build(&self, ctx: &WallContext<'_>, _parts: &mut Particles<2>) -> crate::Result<Walls> {
        normal_force::walls(*self, ctx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Monaghan & Kos 2001 with SPEC §5's settled points, evaluated by hand (c = 10, h = 1,
    /// p0 = 0.5, β = 1): A = (0.01c² + βc|v·n| while approaching)/h, R = A(1 − q)/√q with
    /// q = y/2p0, P = ½(1 + cos πx/p0).
    #[test]
    fn magnitude_is_the_published_law() {
        let s = Scales {
            p0: 0.5,
            h: 1.0,
            c: 10.0,
            beta: 1.0,
        };
        let law = MonaghanKos {};
        let r = 0.5 / 0.5f64.sqrt(); // (1 − q)/√q at q = ½
        for (y, x, vn, want) in [
            (0.5, 0.0, 0.0, r),         // A = 1 at rest
            (0.5, 0.0, -2.0, 21.0 * r), // approaching: A = 1 + 20
            (0.5, 0.0, 2.0, r),         // receding: the velocity term is off
            (0.5, 0.25, 0.0, 0.5 * r),  // P(p0/2) = ½
            (1.2, 0.0, 0.0, 0.0),       // q ≥ 1
            (0.5, 0.6, 0.0, 0.0),       // |x| ≥ p0
        ] {
            let got = law.magnitude(&s, y, x, vn);
            assert!(
                (got - want).abs() < 1e-12,
                "y = {y}, x = {x}, vn = {vn}: {got} vs {want}"
            );
        }
        // h = ½ and β = 2, so that a 1/h or a β read wrongly shows: A = (1 + 2·10·2)/½ = 82
        // approaching at 2 m/s, (0.01c²)/h = 2 at rest.
        let s = Scales {
            h: 0.5,
            beta: 2.0,
            ..s
        };
        for (y, x, vn, want) in [(0.5, 0.0, -2.0, 82.0 * r), (0.5, 0.0, 0.0, 2.0 * r)] {
            let got = law.magnitude(&s, y, x, vn);
            assert!(
                (got - want).abs() < 1e-12 * want,
                "h = ½, β = 2, y = {y}, vn = {vn}: {got} vs {want}"
            );
        }
    }
    /// The printed (5.1–5.2), kept as the named variant `monaghan-kos-printed`, evaluated by
    /// hand at the same scales: A = (0.01c + βc v·n)/h only while approaching, R = A(1 − q)/√q
    /// for every q > 0 (attractive beyond q = 1), P for every x < p0.
    #[test]
    fn printed_magnitude_is_the_printed_law() {
        let s = Scales {
            p0: 0.5,
            h: 1.0,
            c: 10.0,
            beta: 1.0,
        };
        let law = MonaghanKosPrinted {};
        let r = |q: f64| (1.0 - q) / q.sqrt();
        for (y, x, vn, want) in [
            (0.5, 0.0, -2.0, (0.1 - 20.0) * r(0.5)), // A = 0.01c + βc·vn = 0.1 − 20
            (0.25, 0.0, -1.0, (0.1 - 10.0) * r(0.25)),
            (1.5, 0.0, -1.0, (0.1 - 10.0) * r(1.5)), // q = 1.5: no cut-off
            (0.5, 0.25, -1.0, (0.1 - 10.0) * r(0.5) * 0.5),
            (0.5, 0.0, 1.0, 0.0),  // receding: off
            (0.5, 0.6, -1.0, 0.0), // x ≥ p0
        ] {
            let got = law.magnitude(&s, y, x, vn);
            assert!(
                (got - want).abs() < 1e-12 * want.abs().max(1.0),
                "y = {y}, x = {x}, vn = {vn}: {got} vs {want}"
            );
        }
        // h = ½ and β = 2: A = (0.1 + 2·10·(−2))/½ = −79.8.
        let s = Scales {
            h: 0.5,
            beta: 2.0,
            ..s
        };
        let (got, want) = (law.magnitude(&s, 0.5, 0.0, -2.0), -79.8 * r(0.5));
        assert!(
            (got - want).abs() < 1e-12 * want.abs(),
            "h = ½, β = 2: {got} vs {want}"
        );
    }
}
