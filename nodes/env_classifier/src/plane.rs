//! The table plane: a robust least-squares fit of depth = a*u + b*v + c (metres, pixel
//! coordinates) with iterated k-sigma outlier rejection, as the lab's classifier fits the
//! table from a ring of depth just outside the plate.

/// depth (m) = a*u + b*v + c over pixel coordinates (u column, v row).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Depth change per column (m/px).
    pub a: f64,
    /// Depth change per row (m/px).
    pub b: f64,
    /// Depth at pixel (0, 0) (m).
    pub c: f64,
}

impl Plane {
    /// Depth of the plane at pixel (u, v), metres.
    pub fn depth_at(&self, u: f64, v: f64) -> f64 {
        self.a * u + self.b * v + self.c
    }
}

/// The result of a robust fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFit {
    /// The plane.
    pub plane: Plane,
    /// Points kept after the last rejection round.
    pub inliers: usize,
    /// RMS residual of the inliers (m).
    pub rms: f64,
}

/// Least squares of depth = a*u + b*v + c over `(u, v, depth)` points. `None` when there
/// are fewer than 3 points or they do not span a plane (all on a line).
pub fn fit_plane(points: &[(f64, f64, f64)]) -> Option<Plane> {
    fit_weighted(points, &vec![true; points.len()])
}

fn fit_weighted(points: &[(f64, f64, f64)], keep: &[bool]) -> Option<Plane> {
    let n = keep.iter().filter(|k| **k).count();
    if n < 3 {
        return None;
    }
    // Centre the coordinates for a well-conditioned system.
    let (mut mu, mut mv, mut md) = (0.0, 0.0, 0.0);
    for (p, _) in points.iter().zip(keep).filter(|(_, k)| **k) {
        mu += p.0;
        mv += p.1;
        md += p.2;
    }
    let nf = n as f64;
    let (mu, mv, md) = (mu / nf, mv / nf, md / nf);
    let (mut suu, mut suv, mut svv, mut sud, mut svd) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (p, _) in points.iter().zip(keep).filter(|(_, k)| **k) {
        let (u, v, d) = (p.0 - mu, p.1 - mv, p.2 - md);
        suu += u * u;
        suv += u * v;
        svv += v * v;
        sud += u * d;
        svd += v * d;
    }
    let det = suu * svv - suv * suv;
    if !det.is_finite() || det.abs() <= 1e-9 * (suu * svv).max(1e-300) {
        return None;
    }
    let a = (sud * svv - svd * suv) / det;
    let b = (svd * suu - sud * suv) / det;
    let c = md - a * mu - b * mv;
    (a.is_finite() && b.is_finite() && c.is_finite()).then_some(Plane { a, b, c })
}

/// Fits, then drops points further than `sigma` standard deviations of the residuals and
/// refits, `iterations` times (stops early when nothing changes). `None` when fewer than
/// `min_points` points remain or the points do not span a plane.
pub fn fit_plane_robust(
    points: &[(f64, f64, f64)],
    sigma: f64,
    iterations: usize,
    min_points: usize,
) -> Option<PlaneFit> {
    let min_points = min_points.max(3);
    if points.len() < min_points {
        return None;
    }
    let mut keep = vec![true; points.len()];
    let mut plane = fit_weighted(points, &keep)?;
    for _ in 0..iterations {
        let res: Vec<f64> = points
            .iter()
            .map(|p| p.2 - plane.depth_at(p.0, p.1))
            .collect();
        let kept: Vec<f64> = res
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| *r)
            .collect();
        let sd = (kept.iter().map(|r| r * r).sum::<f64>() / kept.len().max(1) as f64).sqrt();
        // A floor on the threshold: depth is quantised to 1 mm, so a perfect fit must not
        // reject points half a millimetre off.
        let limit = (sigma * sd).max(1e-4);
        let next: Vec<bool> = res.iter().map(|r| r.abs() <= limit).collect();
        if next == keep {
            break;
        }
        if next.iter().filter(|k| **k).count() < min_points {
            break;
        }
        keep = next;
        plane = fit_weighted(points, &keep)?;
    }
    let (mut ss, mut n) = (0.0, 0usize);
    for (p, _) in points.iter().zip(&keep).filter(|(_, k)| **k) {
        let r = p.2 - plane.depth_at(p.0, p.1);
        ss += r * r;
        n += 1;
    }
    Some(PlaneFit {
        plane,
        inliers: n,
        rms: (ss / n.max(1) as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_plane_is_recovered() {
        let pts: Vec<_> = (0..20)
            .flat_map(|i| (0..20).map(move |j| (i as f64 * 10.0, j as f64 * 7.0)))
            .map(|(u, v)| (u, v, 0.0001 * u - 0.0002 * v + 0.4))
            .collect();
        let p = fit_plane(&pts).unwrap();
        assert!((p.a - 0.0001).abs() < 1e-12 && (p.b + 0.0002).abs() < 1e-12);
        assert!((p.c - 0.4).abs() < 1e-12);
    }

    #[test]
    fn degenerate_points_give_none() {
        assert!(fit_plane(&[]).is_none());
        assert!(fit_plane(&[(0.0, 0.0, 1.0), (1.0, 1.0, 1.0)]).is_none());
        let line: Vec<_> = (0..10).map(|i| (i as f64, i as f64, 0.4)).collect();
        assert!(fit_plane(&line).is_none());
        assert!(fit_plane_robust(&line, 2.0, 3, 3).is_none());
    }
}
