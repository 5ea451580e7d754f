//! Purely geometric confinement (dissertation 5.1.5): no force and no wall particles; after
//! every drift a fluid particle found behind a wall is reflected back across it (the tank face,
//! or the catenary's tangent line at the particle's abscissa) and the normal component of its
//! velocity reversed. The fluid near a wall has a truncated kernel support.

use super::{Boundary, Capabilities, WallContext, WallModel, Walls};
use crate::geometry::catenary::Catenary;
use crate::particles::Particles;
use serde::{Deserialize, Serialize};

/// `boundary.model = "geometric"`: takes no table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GeometricWall {}

impl WallModel for GeometricWall {
    const CAPS: Capabilities = Capabilities {
        reference: "5.1.5",
        acts_through: "reflection of a particle that crossed the wall",
        ..Capabilities::FORCE
    };

    fn build(&self, ctx: &WallContext<'_>, _parts: &mut Particles<2>) -> crate::Result<Walls> {
        Ok(Walls {
            boundary: Box::new(Reflection {
                lo: ctx.lo,
                hi: ctx.hi,
                catenary: ctx.catenary.map(|c| c.curve()),
            }),
            domain: ctx.grown(2.0 * ctx.support),
            warnings: Vec::new(),
        })
    }
}

pub struct Reflection {
    pub lo: [f64; 2],
    pub hi: [f64; 2],
    pub catenary: Option<Catenary>,
}

impl Boundary for Reflection {
    fn name(&self) -> &'static str {
        "geometric"
    }

    /// Reflect every fluid particle found behind a wall, and mark it in `crossed`: the model
    /// confines by putting crossings right, so its penetration count is how often the wall was
    /// crossed within a drift (not 0 by construction).
    fn post_drift(&self, parts: &mut Particles<2>, crossed: &mut [bool]) {
        for i in 0..parts.n_fluid {
            if reflect(
                &mut parts.position[i],
                &mut parts.velocity[i],
                self.lo,
                self.hi,
                self.catenary.as_ref(),
            ) {
                crossed[i] = true;
            }
        }
    }
}

/// The contact safeguard of the walls that do not repel at contact (mirror images, the
/// extrapolated dynamic wall): every fluid particle behind a wall is [`reflect`]ed back and
/// marked in `crossed`. Without a catenary the walls are the faces of `[lo, hi]`.
pub fn put_back_crossed(
    parts: &mut crate::particles::Particles<2>,
    crossed: &mut [bool],
    lo: [f64; 2],
    hi: [f64; 2],
    catenary: Option<&Catenary>,
) {
    let (lo, hi) = match catenary {
        None => (lo, hi),
        Some(_) => ([f64::NEG_INFINITY; 2], [f64::INFINITY; 2]),
    };
    for i in 0..parts.n_fluid {
        if reflect(
            &mut parts.position[i],
            &mut parts.velocity[i],
            lo,
            hi,
            catenary,
        ) {
            crossed[i] = true;
        }
    }
}

/// Reflect a point behind a wall back across it and reverse the normal velocity: across the
/// box face it crossed, or across the catenary's tangent line at its abscissa. Returns whether
/// the point was behind a wall.
pub fn reflect(
    x: &mut [f64; 2],
    v: &mut [f64; 2],
    lo: [f64; 2],
    hi: [f64; 2],
    catenary: Option<&Catenary>,
) -> bool {
    match catenary {
        None => {
            let mut hit = false;
            for a in 0..2 {
                if x[a] < lo[a] {
                    x[a] = 2.0 * lo[a] - x[a];
                    v[a] = v[a].abs();
                    hit = true;
                } else if x[a] > hi[a] {
                    x[a] = 2.0 * hi[a] - x[a];
                    v[a] = -v[a].abs();
                    hit = true;
                }
            }
            hit
        }
        Some(c) => {
            if !(x[0].abs() < c.half_width() && x[1] < c.f(x[0])) {
                return false;
            }
            let (_, e) = c.frame(x[0]);
            let s = (x[1] - c.f(x[0])) * e[1];
            x[0] -= 2.0 * s * e[0];
            x[1] -= 2.0 * s * e[1];
            let vn = v[0] * e[0] + v[1] * e[1];
            if vn < 0.0 {
                v[0] -= 2.0 * vn * e[0];
                v[1] -= 2.0 * vn * e[1];
            }
            true
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reflection across a catenary wall is the mirror image across the tangent line at the
    /// point's abscissa: the offset from the foot P = (x0, f(x0)) keeps its tangential part and
    /// flips its normal part, the approaching normal velocity is reversed and the tangential
    /// one kept; a point above the curve is left alone. Across a box face, the mirror image.
    #[test]
    fn reflection_is_the_mirror_image_across_the_wall() {
        let c = Catenary::default();
        for x0 in [-0.6, -0.2, 0.0, 0.35, 0.7] {
            let (t, e) = c.frame(x0);
            let foot = [x0, c.f(x0)];
            let mut x = [x0, foot[1] - 0.01];
            let mut v = [0.3, -1.0];
            let (d0, v0) = ([x[0] - foot[0], x[1] - foot[1]], v);
            assert!(reflect(&mut x, &mut v, [-2.0, 0.0], [2.0, 3.0], Some(&c)));
            let d1 = [x[0] - foot[0], x[1] - foot[1]];
            let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
            assert!(
                (dot(d1, e) + dot(d0, e)).abs() < 1e-15,
                "x0 = {x0}: normal part"
            );
            assert!(
                (dot(d1, t) - dot(d0, t)).abs() < 1e-15,
                "x0 = {x0}: tangential part"
            );
            let vn0 = dot(v0, e);
            if vn0 < 0.0 {
                assert!(
                    (dot(v, e) + vn0).abs() < 1e-15,
                    "x0 = {x0}: normal velocity"
                );
            }
            assert!(
                (dot(v, t) - dot(v0, t)).abs() < 1e-15,
                "x0 = {x0}: tangential velocity"
            );
            let mut above = [x0, foot[1] + 0.01];
            let mut va = [0.0, -1.0];
            assert!(!reflect(
                &mut above,
                &mut va,
                [-2.0, 0.0],
                [2.0, 3.0],
                Some(&c)
            ));
        }
        // A box away from the origin and not of unit size (so that 2·lo and 2·hi are not
        // 2/lo and 2/hi), exact binary values: across the low x face and the high y face, then
        // the high x face and the low y face.
        let (lo, hi) = ([0.25, -0.5], [1.0, 1.5]);
        let (mut x, mut v) = ([0.125, 1.75], [-2.0, 1.0]);
        assert!(reflect(&mut x, &mut v, lo, hi, None));
        assert_eq!((x, v), ([0.375, 1.25], [2.0, -1.0]));
        let (mut x, mut v) = ([1.5, -0.75], [3.0, -0.5]);
        assert!(reflect(&mut x, &mut v, lo, hi, None));
        assert_eq!((x, v), ([0.5, -0.25], [-3.0, 0.5]));
        let (mut x, mut v) = ([0.5, 0.5], [3.0, -0.5]);
        assert!(!reflect(&mut x, &mut v, lo, hi, None));
        assert_eq!((x, v), ([0.5, 0.5], [3.0, -0.5]));
    }
}
