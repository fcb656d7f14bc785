//! The filter's quadratic programme: the point of a polytope
//! {u : a_k . u <= b_k} closest to a desired command, exactly, in 2 or 3
//! variables, without allocation.
//!
//! Seidel's incremental method for LP-type problems, applied to the
//! projection: the constraints are taken in order; while the current
//! optimum satisfies the next one it stays, otherwise the new optimum lies
//! on that constraint's boundary and is the projection onto it, subject to
//! the constraints before it: the same problem in one dimension fewer.
//! Recursion ends at a point (dimension 0). The work is bounded by
//! m^D constraint tests (m constraints, D = 2 or 3), and is about m D! when
//! the binding constraints come early.

/// One linear constraint a . u <= b.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfSpace {
    /// The normal a (the unused third coordinate is 0 in 2-D).
    pub a: [f32; 3],
    /// The bound b.
    pub b: f32,
}

/// An affine subspace x0 + sum_i y_i e_i with orthonormal e_i.
#[derive(Clone, Copy, Debug)]
struct Flat {
    origin: [f32; 3],
    basis: [[f32; 3]; 3],
    dim: usize,
}

fn dot(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn axpy(x: &[f32; 3], s: f32, y: &[f32; 3]) -> [f32; 3] {
    [x[0] + s * y[0], x[1] + s * y[1], x[2] + s * y[2]]
}

/// How far beyond its bound a constraint may be and count as met, for
/// rounding: relative to the bound and the point's size.
fn slack(c: &HalfSpace, x: &[f32; 3]) -> f32 {
    1e-5 * (1.0 + c.b.abs() + crate::control::math::sqrt(dot(x, x) * dot(&c.a, &c.a)))
}

impl Flat {
    /// The whole space of `dim` coordinates.
    fn space(dim: usize) -> Self {
        let mut basis = [[0.0; 3]; 3];
        for (k, e) in basis.iter_mut().enumerate().take(dim) {
            e[k] = 1.0;
        }
        Self { origin: [0.0; 3], basis, dim }
    }

    /// The point of the flat nearest `x`.
    fn nearest(&self, x: &[f32; 3]) -> [f32; 3] {
        let d = [x[0] - self.origin[0], x[1] - self.origin[1], x[2] - self.origin[2]];
        let mut p = self.origin;
        for e in &self.basis[..self.dim] {
            p = axpy(&p, dot(&d, e), e);
        }
        p
    }

    /// The flat's intersection with the hyperplane a . x = b, or `None` if
    /// the hyperplane is parallel to it.
    fn cut(&self, c: &HalfSpace) -> Option<Self> {
        // g: the component of a within the flat.
        let mut g = [0.0; 3];
        for e in &self.basis[..self.dim] {
            g = axpy(&g, dot(&c.a, e), e);
        }
        let g2 = dot(&g, &g);
        if g2.is_nan() || g2 <= 1e-12 * dot(&c.a, &c.a) {
            return None;
        }
        let origin = axpy(&self.origin, (c.b - dot(&c.a, &self.origin)) / g2, &g);
        let inv = 1.0 / crate::control::math::sqrt(g2);
        let normal = [g[0] * inv, g[1] * inv, g[2] * inv];
        // An orthonormal basis of the flat's directions orthogonal to the
        // normal (Gram-Schmidt), one fewer: from the flat's directions
        // least parallel to the normal first, so that a direction nearly
        // along the normal (whose remainder is mostly rounding) never sets
        // the edge's direction.
        let mut rest = [[0.0; 3]; 3];
        let mut left = [0.0f32; 3];
        for (k, e) in self.basis[..self.dim].iter().enumerate() {
            rest[k] = axpy(e, -dot(e, &normal), &normal);
            left[k] = dot(&rest[k], &rest[k]);
        }
        // At most three: sorted by swaps, largest remainder first.
        let mut order = [0, 1, 2];
        for i in 0..self.dim {
            for j in i + 1..self.dim {
                if left[order[j]] > left[order[i]] {
                    order.swap(i, j);
                }
            }
        }
        let mut basis = [[0.0; 3]; 3];
        let mut dim = 0;
        for &k in &order[..self.dim] {
            let mut v = rest[k];
            for b in &basis[..dim] {
                v = axpy(&v, -dot(&v, b), b);
            }
            let n2 = dot(&v, &v);
            if n2 > 1e-6 && dim + 1 < self.dim {
                let inv = crate::control::math::inv_sqrt(n2);
                basis[dim] = [v[0] * inv, v[1] * inv, v[2] * inv];
                dim += 1;
            }
        }
        Some(Self { origin, basis, dim })
    }
}

/// The point of `flat` nearest `target` that meets every constraint of
/// `constraints`, or `None` if there is none.
fn nearest_within(flat: &Flat, target: &[f32; 3], constraints: &[HalfSpace]) -> Option<[f32; 3]> {
    let mut x = flat.nearest(target);
    for (k, c) in constraints.iter().enumerate() {
        if dot(&c.a, &x) <= c.b + slack(c, &x) {
            continue;
        }
        if flat.dim == 0 {
            return None;
        }
        let edge = flat.cut(c)?;
        x = nearest_within(&edge, target, &constraints[..k])?;
    }
    Some(x)
}

/// The point u nearest `target` with a_k . u <= b_k for every constraint,
/// in `dim` (2 or 3) coordinates; `None` if the constraints cannot all be
/// met. Constraints met to within a relative 1e-5 count as met.
///
/// ```
/// use flocktune_firmware::control::safety::qp::{nearest_feasible, HalfSpace};
/// // u_x <= 1 and u_y <= 2: (3, 3) goes to the corner (1, 2).
/// let c = [HalfSpace { a: [1.0, 0.0, 0.0], b: 1.0 }, HalfSpace { a: [0.0, 1.0, 0.0], b: 2.0 }];
/// let u = nearest_feasible(2, &[3.0, 3.0, 0.0], &c).unwrap();
/// assert!((u[0] - 1.0).abs() < 1e-6 && (u[1] - 2.0).abs() < 1e-6);
/// ```
pub fn nearest_feasible(dim: usize, target: &[f32; 3], constraints: &[HalfSpace]) -> Option<[f32; 3]> {
    nearest_within(&Flat::space(dim.min(3)), target, constraints)
}

/// The point nearest `target` that meets as many of `constraints` as a
/// greedy pass in their order can keep: each is kept when it can be met
/// together with those kept before it, and skipped otherwise (Seidel's
/// step, with a failed step skipping the constraint instead of failing).
/// Reorders `constraints` so the kept ones come first, and returns the
/// point and how many were kept; with every constraint kept the point is
/// [`nearest_feasible`]'s.
pub fn nearest_keeping_most(
    dim: usize,
    target: &[f32; 3],
    constraints: &mut [HalfSpace],
) -> ([f32; 3], usize) {
    let flat = Flat::space(dim.min(3));
    let mut x = flat.nearest(target);
    let mut kept = 0;
    for k in 0..constraints.len() {
        let c = constraints[k];
        let met = dot(&c.a, &x) <= c.b + slack(&c, &x);
        if !met {
            match flat.cut(&c).and_then(|edge| nearest_within(&edge, target, &constraints[..kept])) {
                Some(y) if y.iter().all(|v| v.is_finite()) => x = y,
                _ => continue,
            }
        }
        constraints.swap(kept, k);
        kept += 1;
    }
    (x, kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn h(a: [f32; 3], b: f32) -> HalfSpace {
        HalfSpace { a, b }
    }

    #[test]
    fn literal_projections() {
        // Inside: unchanged.
        assert_eq!(nearest_feasible(2, &[0.5, 0.5, 0.0], &[h([1.0, 0.0, 0.0], 1.0)]), Some([0.5, 0.5, 0.0]));
        // Onto one line x + y <= 1 from (1, 1): (0.5, 0.5).
        let p = nearest_feasible(2, &[1.0, 1.0, 0.0], &[h([1.0, 1.0, 0.0], 1.0)]).unwrap();
        assert!((p[0] - 0.5).abs() < 1e-6 && (p[1] - 0.5).abs() < 1e-6, "{p:?}");
        // The order of the constraints does not change the answer.
        let c = [h([1.0, 0.0, 0.0], 1.0), h([0.0, 1.0, 0.0], 2.0), h([1.0, 1.0, 0.0], 2.5)];
        let mut r = c;
        r.reverse();
        let (a, b) = (
            nearest_feasible(2, &[3.0, 3.0, 0.0], &c).unwrap(),
            nearest_feasible(2, &[3.0, 3.0, 0.0], &r).unwrap(),
        );
        assert!((a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5, "{a:?} {b:?}");
        // On x = 1 and x + y = 2.5: (1, 1.5), nearer than (0.5, 2) on y = 2.
        assert!((a[0] - 1.0).abs() < 1e-5 && (a[1] - 1.5).abs() < 1e-5, "{a:?}");
        // Three faces in 3-D: the corner.
        let c3 = [h([1.0, 0.0, 0.0], 1.0), h([0.0, 1.0, 0.0], 1.0), h([0.0, 0.0, 1.0], 1.0)];
        let corner = nearest_feasible(3, &[5.0, 5.0, 5.0], &c3).unwrap();
        assert!(corner.iter().all(|x| (x - 1.0).abs() < 1e-6), "{corner:?}");
        // Keeping most: every constraint when they can all be met, the
        // same point; x <= -1 then x >= 1: the first kept, the second not.
        let mut all = c;
        let (x, kept) = nearest_keeping_most(2, &[3.0, 3.0, 0.0], &mut all);
        assert_eq!(kept, 3);
        assert!((x[0] - 1.0).abs() < 1e-5 && (x[1] - 1.5).abs() < 1e-5, "{x:?}");
        let mut clash = [h([1.0, 0.0, 0.0], -1.0), h([-1.0, 0.0, 0.0], -1.0), h([0.0, 1.0, 0.0], 0.5)];
        let (x, kept) = nearest_keeping_most(2, &[0.0, 2.0, 0.0], &mut clash);
        assert_eq!(kept, 2);
        assert_eq!(clash[1], h([0.0, 1.0, 0.0], 0.5));
        assert!((x[0] + 1.0).abs() < 1e-6 && (x[1] - 0.5).abs() < 1e-6, "{x:?}");
        // x <= -1 and -x <= -1 (x >= 1): infeasible.
        assert_eq!(
            nearest_feasible(2, &[0.0, 0.0, 0.0], &[h([1.0, 0.0, 0.0], -1.0), h([-1.0, 0.0, 0.0], -1.0)]),
            None
        );
    }
}
