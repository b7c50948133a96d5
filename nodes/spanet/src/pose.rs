//! An item's pose in the camera optical frame (REP-103: z forward, x right, y down):
//! its centre from the median depth inside its box, x along the skewering axis projected
//! on the table plane, z along the plane's normal pointing away from the table. The axis is
//! SPANet's, or the item's own long axis measured in depth ([`shape_axis`]) where its shape
//! shows one plainly.

use nalgebra::{Matrix3, Point3, Rotation3, UnitQuaternion, Vector3};

/// Pinhole intrinsics (from camera_info K).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length x (px).
    pub fx: f64,
    /// Focal length y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
}

impl Intrinsics {
    /// From a row-major 3x3 K; `None` when the focal lengths are not positive and finite.
    pub fn from_k(k: &[f64; 9]) -> Option<Self> {
        let i = Self {
            fx: k[0],
            fy: k[4],
            cx: k[2],
            cy: k[5],
        };
        (i.fx.is_finite()
            && i.fy.is_finite()
            && i.fx > 0.0
            && i.fy > 0.0
            && i.cx.is_finite()
            && i.cy.is_finite())
        .then_some(i)
    }

    /// Pixel (u, v) at depth z (m) -> point in the optical frame.
    pub fn deproject(&self, u: f64, v: f64, z: f64) -> Point3<f64> {
        Point3::new((u - self.cx) / self.fx * z, (v - self.cy) / self.fy * z, z)
    }
}

/// The table plane depth = a*u + b*v + c (m) as the environment classifier fits it, turned
/// into a normal in the optical frame (pointing from the table toward the camera).
pub fn table_normal(plane: [f32; 3], k: &Intrinsics, at: (f64, f64)) -> Option<Vector3<f64>> {
    let depth = |u: f64, v: f64| plane[0] as f64 * u + plane[1] as f64 * v + plane[2] as f64;
    let (u, v) = at;
    let p0 = k.deproject(u, v, depth(u, v));
    let p1 = k.deproject(u + 10.0, v, depth(u + 10.0, v));
    let p2 = k.deproject(u, v + 10.0, depth(u, v + 10.0));
    let n = (p1 - p0).cross(&(p2 - p0));
    let n = n.try_normalize(1e-12)?;
    // Toward the camera (the camera is at the origin, so against the point's direction).
    Some(if n.dot(&p0.coords) > 0.0 { -n } else { n })
}

/// The item's orientation: x along `axis` (optical frame) projected on the plane with
/// normal `normal`, z along the normal. `None` when the axis is (nearly) along the normal.
pub fn orientation(axis: Vector3<f64>, normal: Vector3<f64>) -> Option<UnitQuaternion<f64>> {
    let n = normal.try_normalize(1e-12)?;
    let x = (axis - n * axis.dot(&n)).try_normalize(1e-9)?;
    let y = n.cross(&x);
    let m = Matrix3::from_columns(&[x, y, n]);
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(m),
    ))
}

/// An item's long axis from its shape: the principal direction, on the plane with normal
/// `normal`, of the points of its upper surface, and its elongation (the square root of
/// the ratio of the two principal variances: 1 for a disc, 1.5 for a 3:2 block; a uniform
/// rectangle a by b gives a/b). `None` for fewer than three points or a degenerate normal.
pub fn shape_axis(points: &[Point3<f64>], normal: Vector3<f64>) -> Option<(Vector3<f64>, f64)> {
    let n = normal.try_normalize(1e-12)?;
    if points.len() < 3 {
        return None;
    }
    // Any unit vector on the plane, and the one across it.
    let seed = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (seed - n * seed.dot(&n)).try_normalize(1e-12)?;
    let e2 = n.cross(&e1);
    let count = points.len() as f64;
    let mean = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / count;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = p.coords - mean;
        let (a, b) = (d.dot(&e1), d.dot(&e2));
        sxx += a * a;
        sxy += a * b;
        syy += b * b;
    }
    let (sxx, sxy, syy) = (sxx / count, sxy / count, syy / count);
    // Eigenvalues of [[sxx, sxy], [sxy, syy]] and the direction of the larger.
    let half_trace = (sxx + syy) / 2.0;
    let root = (((sxx - syy) / 2.0).powi(2) + sxy * sxy).sqrt();
    let (major, minor) = (half_trace + root, (half_trace - root).max(0.0));
    if !(major.is_finite() && major > 0.0) {
        return None;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let axis = e1 * angle.cos() + e2 * angle.sin();
    let elongation = if minor > 0.0 {
        (major / minor).sqrt()
    } else {
        f64::INFINITY
    };
    Some((axis, elongation))
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: Intrinsics = Intrinsics {
        fx: 615.0,
        fy: 615.0,
        cx: 319.5,
        cy: 239.5,
    };

    #[test]
    fn deproject_inverts_projection() {
        let p = K.deproject(400.0, 100.0, 0.4);
        assert!(((p.x / p.z) * K.fx + K.cx - 400.0).abs() < 1e-9);
        assert!(((p.y / p.z) * K.fy + K.cy - 100.0).abs() < 1e-9);
        assert!(Intrinsics::from_k(&[0.0; 9]).is_none());
    }

    #[test]
    fn a_flat_table_seen_from_above_has_its_normal_toward_the_camera() {
        let n = table_normal([0.0, 0.0, 0.4], &K, (320.0, 240.0)).unwrap();
        assert!((n - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
        // Orientation: x along the image x axis, z toward the camera.
        let q = orientation(Vector3::new(1.0, 0.0, 0.2), n).unwrap();
        let r = q.to_rotation_matrix();
        assert!((r.matrix().column(0) - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-9);
        assert!((r.matrix().column(2) - n).norm() < 1e-9);
        assert!(orientation(n, n).is_none());
    }

    #[test]
    fn the_shape_axis_of_a_tilted_block_is_its_long_side() {
        // A 48 x 32 mm block of points at 30 deg on a plane tilted about x, as the camera
        // sees the plate.
        let n = Vector3::new(0.0, -0.5, -1.0).normalize();
        let e1 = Vector3::x();
        let e2 = n.cross(&e1);
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let long = e1 * c + e2 * s;
        let across = n.cross(&long);
        let mut pts = Vec::new();
        for i in 0..=48 {
            for j in 0..=32 {
                let p = long * (f64::from(i) - 24.0) * 1e-3 + across * (f64::from(j) - 16.0) * 1e-3;
                pts.push(Point3::from(Vector3::new(0.01, 0.02, 0.4) + p));
            }
        }
        let (axis, elongation) = shape_axis(&pts, n).unwrap();
        assert!(axis.dot(&long).abs() > 0.9999, "{axis:?} vs {long:?}");
        assert!((elongation - 1.5).abs() < 0.05, "{elongation}");
        // A square has no long axis to speak of.
        let square: Vec<_> = pts
            .iter()
            .filter(|p| (p.coords - Vector3::new(0.01, 0.02, 0.4)).dot(&long).abs() <= 0.016)
            .copied()
            .collect();
        let (_, e) = shape_axis(&square, n).unwrap();
        assert!((e - 1.0).abs() < 0.05, "{e}");
        assert!(shape_axis(&pts[..2], n).is_none());
        assert!(shape_axis(&pts, Vector3::zeros()).is_none());
    }
}
