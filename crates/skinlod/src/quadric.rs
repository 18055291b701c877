//! Plane quadrics (Garland & Heckbert 1997), one per vertex and example pose.
//!
//! A quadric `Q` is a symmetric 4x4 matrix; the error of a point `p` is `[p;1]^T Q [p;1]`,
//! the weighted sum of squared distances from `p` to the planes accumulated into `Q`.
//! Following method.md, triangle `f` in pose `j` contributes `K_f^j = area * [n;d][n;d]^T`.
//!
//! Besides the matrix, a quadric carries the total weight (area) it accumulated, so that
//! `error / weight` is a mean squared distance: that is what the error-bounded mode compares
//! against a distance threshold.

use glam::{DAffine3, DMat3, DVec3};
use std::ops::{Add, AddAssign};

/// A symmetric 4x4 quadric `[[A, b], [b^T, c]]` plus the weight it accumulated.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Quadric {
    /// Upper triangle of the 3x3 block `A`: `a00, a01, a02, a11, a12, a22`.
    pub a: [f64; 6],
    /// The vector `b` (last column without the corner).
    pub b: DVec3,
    /// The corner `c`.
    pub c: f64,
    /// Sum of the weights of the planes in this quadric.
    pub weight: f64,
}

impl Quadric {
    /// The quadric of the plane `n . p + d = 0` (n of unit length), scaled by `weight`.
    pub fn from_plane(n: DVec3, d: f64, weight: f64) -> Self {
        Quadric {
            a: [
                weight * n.x * n.x,
                weight * n.x * n.y,
                weight * n.x * n.z,
                weight * n.y * n.y,
                weight * n.y * n.z,
                weight * n.z * n.z,
            ],
            b: n * (weight * d),
            c: weight * d * d,
            weight,
        }
    }

    /// The area-weighted plane quadric of triangle `(p0, p1, p2)`. A degenerate triangle has no
    /// plane and contributes nothing.
    pub fn from_triangle(p0: DVec3, p1: DVec3, p2: DVec3) -> Self {
        let cross = (p1 - p0).cross(p2 - p0);
        let len = cross.length();
        if !(len > 0.0 && len.is_finite()) {
            return Quadric::default();
        }
        let n = cross / len;
        Quadric::from_plane(n, -n.dot(p0), 0.5 * len)
    }

    /// The 3x3 block `A` as a matrix.
    pub fn a_matrix(&self) -> DMat3 {
        let a = &self.a;
        DMat3::from_cols(
            DVec3::new(a[0], a[1], a[2]),
            DVec3::new(a[1], a[3], a[4]),
            DVec3::new(a[2], a[4], a[5]),
        )
    }

    /// `A p` without building the matrix.
    #[inline]
    pub fn a_mul(&self, p: DVec3) -> DVec3 {
        let a = &self.a;
        DVec3::new(
            a[0] * p.x + a[1] * p.y + a[2] * p.z,
            a[1] * p.x + a[3] * p.y + a[4] * p.z,
            a[2] * p.x + a[4] * p.y + a[5] * p.z,
        )
    }

    /// `Q [u; s]` for a homogeneous vector with last coordinate `s`, returned as
    /// `(xyz part, w part)`.
    #[inline]
    pub fn mul_homogeneous(&self, u: DVec3, s: f64) -> (DVec3, f64) {
        (self.a_mul(u) + self.b * s, self.b.dot(u) + self.c * s)
    }

    /// The error `[p;1]^T Q [p;1]`.
    #[inline]
    pub fn error(&self, p: DVec3) -> f64 {
        p.dot(self.a_mul(p)) + 2.0 * self.b.dot(p) + self.c
    }

    /// The quadric `T^T Q T` of the rest-space point `v` that the affine map `T` sends into
    /// the space where `Q` was built: `error(T v) == pulled_back(T).error(v)`.
    ///
    /// This is how a posed quadric becomes a function of the rest position (method.md step 1).
    pub fn pulled_back(&self, t: &DAffine3) -> Quadric {
        let m = t.matrix3;
        let tr = t.translation;
        let am = DMat3::from_cols(
            self.a_mul(m.x_axis),
            self.a_mul(m.y_axis),
            self.a_mul(m.z_axis),
        );
        // A' = M^T A M, symmetric: only its upper triangle is needed.
        let c0 = am.x_axis;
        let c1 = am.y_axis;
        let c2 = am.z_axis;
        let a = [
            m.x_axis.dot(c0),
            m.x_axis.dot(c1),
            m.x_axis.dot(c2),
            m.y_axis.dot(c1),
            m.y_axis.dot(c2),
            m.z_axis.dot(c2),
        ];
        let atb = self.a_mul(tr) + self.b;
        let b = DVec3::new(m.x_axis.dot(atb), m.y_axis.dot(atb), m.z_axis.dot(atb));
        let c = tr.dot(self.a_mul(tr)) + 2.0 * self.b.dot(tr) + self.c;
        Quadric {
            a,
            b,
            c,
            weight: self.weight,
        }
    }

    /// The point minimising the error, or `None` when `A` is too ill-conditioned for the
    /// minimiser to be meaningful (flat or linear neighbourhoods), in which case callers fall
    /// back to a constrained placement.
    pub fn minimizer(&self) -> Option<DVec3> {
        // `-A^-1 b` by the adjugate, as `DMat3::inverse` computes it, with each product
        // rounded as there (so the same bits), from the six distinct cofactors of the
        // symmetric `A` instead of nine and without building the matrix: this runs for
        // every edge the queue orders, several poses each.
        let [a0, a1, a2, a3, a4, a5] = self.a;
        let c00 = a3 * a5 - a4 * a4;
        let c01 = a4 * a2 - a5 * a1;
        let c02 = a1 * a4 - a2 * a3;
        let c11 = a5 * a0 - a2 * a2;
        let c12 = a2 * a1 - a0 * a4;
        let c22 = a0 * a3 - a1 * a1;
        let det = (a2 * c02 + a4 * c12) + a5 * c22;
        let scale = (a0 + a3 + a5) / 3.0;
        // A relative determinant test: det(A) compared with the cube of its mean eigenvalue.
        if !(scale > 0.0) || det.abs() <= 1e-9 * scale * scale * scale {
            return None;
        }
        let inv = 1.0 / det;
        let b = self.b;
        let row = |x: f64, y: f64, z: f64| (x * inv) * b.x + (y * inv) * b.y + (z * inv) * b.z;
        let p = -DVec3::new(row(c00, c01, c02), row(c01, c11, c12), row(c02, c12, c22));
        p.is_finite().then_some(p)
    }

    /// A lower bound of the error anywhere, and of any error computed from this quadric: the
    /// error at [`Quadric::minimizer`] less a rounding margin, or zero where the minimiser
    /// is ill-conditioned (the error of a sum of squared plane distances is never negative).
    /// What an edge can cost at best, used to order collapses before solving them.
    ///
    /// The margin is relative to the size of the error's terms, not of the error: the error
    /// is a difference of terms far larger than itself where planes nearly meet, and a
    /// bound above a cost by that rounding reorders collapses whose costs differ by it.
    pub fn minimum_bound(&self) -> f64 {
        match self.minimizer() {
            Some(p) => {
                let ap = self.a_mul(p);
                let scale = self.c.abs() + 2.0 * self.b.dot(p).abs() + p.dot(ap).abs();
                (self.error(p) - 1e-12 * scale).max(0.0)
            }
            None => 0.0,
        }
    }

    /// The point of the segment `p0 + t (p1 - p0)`, `t` in `[0, 1]`, minimising the error,
    /// with its parameter `t`. Exact: the error restricted to a line is a 1-D quadratic.
    pub fn segment_minimizer(&self, p0: DVec3, p1: DVec3) -> (DVec3, f64) {
        let e = p1 - p0;
        let ae = self.a_mul(e);
        let curvature = e.dot(ae);
        let slope = ae.dot(p0) + self.b.dot(e);
        let t = if curvature > 1e-300 {
            (-slope / curvature).clamp(0.0, 1.0)
        } else {
            // Constant or linear along the edge: the better endpoint, or the midpoint on a tie.
            let (e0, e1) = (self.error(p0), self.error(p1));
            if e0 < e1 {
                0.0
            } else if e1 < e0 {
                1.0
            } else {
                0.5
            }
        };
        (p0 + e * t, t)
    }
}

impl Add for Quadric {
    type Output = Quadric;
    fn add(mut self, o: Quadric) -> Quadric {
        self += o;
        self
    }
}

impl AddAssign for Quadric {
    fn add_assign(&mut self, o: Quadric) {
        for i in 0..6 {
            self.a[i] += o.a[i];
        }
        self.b += o.b;
        self.c += o.c;
        self.weight += o.weight;
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    proptest! {
        /// The minimum bound is never negative and never above the error anywhere (random
        /// points, and the minimiser).
        #[test]
        fn minimum_bound_is_below_every_error(
            planes in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -2.0f64..2.0, 0.01f64..3.0), 1..6),
            points in proptest::collection::vec((-5.0f64..5.0, -5.0f64..5.0, -5.0f64..5.0), 1..8),
        ) {
            let mut q = Quadric::default();
            for &(x, y, z, d, w) in &planes {
                let n = DVec3::new(x, y, z).normalize_or(DVec3::Z);
                q += Quadric::from_plane(n, d, w);
            }
            let bound = q.minimum_bound();
            prop_assert!(bound >= 0.0);
            for &(x, y, z) in &points {
                let e = q.error(DVec3::new(x, y, z));
                prop_assert!(bound <= e * (1.0 + 1e-9) + 1e-12, "bound {bound} > error {e}");
            }
            if let Some(p) = q.minimizer() {
                prop_assert!(bound <= q.error(p).max(0.0) + 1e-12);
            }
        }
    }

    proptest! {
        /// The minimiser from the six cofactors is, bit for bit, `-(A^-1 b)` through glam's
        /// general inverse (the reference it replaced), wherever the determinant test passes,
        /// and there the error's gradient `2 (A p + b)` vanishes (up to rounding).
        #[test]
        fn minimizer_is_glams_inverse_bit_for_bit(
            planes in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -2.0f64..2.0, 0.01f64..3.0), 1..8),
        ) {
            let mut q = Quadric::default();
            for &(x, y, z, d, w) in &planes {
                let n = DVec3::new(x, y, z).normalize_or(DVec3::Z);
                q += Quadric::from_plane(n, d, w);
            }
            let a = q.a_matrix();
            let scale = (q.a[0] + q.a[3] + q.a[5]) / 3.0;
            let conditioned = scale > 0.0 && a.determinant().abs() > 1e-9 * scale * scale * scale;
            let reference = conditioned.then(|| -(a.inverse() * q.b)).filter(|p| p.is_finite());
            let p = q.minimizer();
            prop_assert_eq!(p.map(|p| p.to_array().map(f64::to_bits)), reference.map(|p| p.to_array().map(f64::to_bits)));
            if let Some(p) = p {
                let gradient = q.a_mul(p) + q.b;
                let size = q.a.iter().map(|x| x.abs()).sum::<f64>() * (1.0 + p.length()) + q.b.length();
                prop_assert!(gradient.length() <= 1e-6 * size, "gradient {gradient} at {p}");
            }
        }
    }

    #[test]
    fn minimum_bound_of_a_plane_is_zero_and_of_a_corner_its_minimum() {
        assert_eq!(
            Quadric::from_plane(DVec3::Z, -1.0, 2.0).minimum_bound(),
            0.0
        );
        // Three orthogonal planes through the origin, and a fourth parallel to one of them
        // at z = 2: the least is at z = 1, the two parallel planes contributing 1 each.
        let mut q = Quadric::from_plane(DVec3::X, 0.0, 1.0)
            + Quadric::from_plane(DVec3::Y, 0.0, 1.0)
            + Quadric::from_plane(DVec3::Z, 0.0, 1.0);
        q += Quadric::from_plane(DVec3::Z, -2.0, 1.0);
        assert!((q.minimum_bound() - 2.0).abs() < 1e-8);
    }

    use super::*;

    #[test]
    fn plane_error_is_squared_distance() {
        let q = Quadric::from_plane(DVec3::Z, -1.0, 2.0);
        assert!((q.error(DVec3::new(3.0, -2.0, 4.0)) - 2.0 * 9.0).abs() < 1e-12);
    }

    #[test]
    fn pulled_back_matches_transformed_error() {
        let q = Quadric::from_triangle(
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(1.0, 0.0, 0.5),
            DVec3::new(0.0, 1.2, -0.4),
        ) + Quadric::from_plane(DVec3::X, 0.5, 1.5);
        let t = DAffine3::from_scale_rotation_translation(
            DVec3::new(1.0, 2.0, 0.5),
            glam::DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 1.1),
            DVec3::new(0.4, -1.0, 2.0),
        );
        let v = DVec3::new(-0.3, 0.8, 1.7);
        let direct = q.error(t.transform_point3(v));
        let pulled = q.pulled_back(&t).error(v);
        assert!((direct - pulled).abs() < 1e-10 * direct.abs().max(1.0));
    }

    #[test]
    fn minimizer_of_three_planes_is_their_intersection() {
        let q = Quadric::from_plane(DVec3::X, -1.0, 1.0)
            + Quadric::from_plane(DVec3::Y, -2.0, 1.0)
            + Quadric::from_plane(DVec3::Z, 3.0, 1.0);
        let p = q.minimizer().unwrap();
        assert!((p - DVec3::new(1.0, 2.0, -3.0)).length() < 1e-12);
        let flat = Quadric::from_plane(DVec3::Z, 0.0, 1.0);
        assert!(flat.minimizer().is_none());
    }

    #[test]
    fn segment_minimizer_is_exact() {
        let q = Quadric::from_plane(DVec3::X, -0.25, 1.0);
        let (p, t) = q.segment_minimizer(DVec3::ZERO, DVec3::new(1.0, 1.0, 0.0));
        assert!((t - 0.25).abs() < 1e-12);
        assert!((p.x - 0.25).abs() < 1e-12);
    }
}
