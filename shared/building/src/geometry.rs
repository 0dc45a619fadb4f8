//! 3-D polygon geometry: areas, orientations, and the projection of shading polygons onto a
//! receiving surface along the sun's direction.
//!
//! World frame: x east, y north, z up (metres). Building coordinates are rotated into it by the
//! building's north axis. Azimuths are degrees clockwise from true north; tilt is the angle between
//! the outward normal and the zenith (0 = facing up, 90 = vertical, 180 = facing down).

/// A 3-D vector / point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vec3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Vec3 {
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self { x, y, z }
    }
    pub fn plus(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
    pub fn minus(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
    pub fn scale(self, s: f64) -> Self {
        Self::new(self.x * s, self.y * s, self.z * s)
    }
    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    pub fn cross(self, o: Self) -> Self {
        Self::new(self.y * o.z - self.z * o.y, self.z * o.x - self.x * o.z, self.x * o.y - self.y * o.x)
    }
    pub fn norm(self) -> f64 {
        self.dot(self).sqrt()
    }
    pub fn normalized(self) -> Self {
        let n = self.norm();
        if n > 0.0 { self.scale(1.0 / n) } else { self }
    }
    /// Rotates about the z axis so that the building's y axis points at `north_axis_deg`
    /// (clockwise from true north), as EnergyPlus's `Building` north axis does.
    pub fn rotate_north_axis(self, north_axis_deg: f64) -> Self {
        let (s, c) = north_axis_deg.to_radians().sin_cos();
        Self::new(self.x * c + self.y * s, -self.x * s + self.y * c, self.z)
    }
    /// The unit vector pointing at (`azimuth_deg` clockwise from north, `altitude_deg` above the horizon).
    pub fn from_azimuth_altitude(azimuth_deg: f64, altitude_deg: f64) -> Self {
        let (sa, ca) = azimuth_deg.to_radians().sin_cos();
        let (sh, ch) = altitude_deg.to_radians().sin_cos();
        Self::new(ch * sa, ch * ca, sh)
    }
}

/// Newell's method: the vector normal to a planar polygon, as long as the polygon's area, pointing to
/// the side from which the vertices run counter-clockwise (outwards, in EnergyPlus's convention).
pub fn area_vector(poly: &[Vec3]) -> Vec3 {
    let mut n = Vec3::default();
    for (i, a) in poly.iter().enumerate() {
        let b = poly[(i + 1) % poly.len()];
        n.x += (a.y - b.y) * (a.z + b.z);
        n.y += (a.z - b.z) * (a.x + b.x);
        n.z += (a.x - b.x) * (a.y + b.y);
    }
    n.scale(0.5)
}

pub fn area(poly: &[Vec3]) -> f64 {
    area_vector(poly).norm()
}

pub fn centroid(poly: &[Vec3]) -> Vec3 {
    // Vertex average: exact for the rectangles and convex quadrilaterals of building models, and
    // only used for heights (wind profile) and projection origins.
    let sum = poly.iter().fold(Vec3::default(), |acc, p| acc.plus(*p));
    sum.scale(1.0 / poly.len() as f64)
}

/// Tilt and azimuth (degrees) of an outward unit normal.
pub fn tilt_azimuth(normal: Vec3) -> (f64, f64) {
    let tilt = normal.z.clamp(-1.0, 1.0).acos().to_degrees();
    let horizontal = (normal.x * normal.x + normal.y * normal.y).sqrt();
    let azimuth = if horizontal < 1e-9 { 0.0 } else { normal.x.atan2(normal.y).to_degrees().rem_euclid(360.0) };
    (tilt, azimuth)
}

/// A planar receiving polygon with a 2-D coordinate frame in its plane, for shadow clipping.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneFrame {
    pub origin: Vec3,
    pub u: Vec3,
    pub v: Vec3,
    pub normal: Vec3,
    /// The polygon in (u, v) coordinates, counter-clockwise.
    pub outline: Vec<[f64; 2]>,
    pub area: f64,
}

impl PlaneFrame {
    /// `poly` must be planar and convex (building surfaces and windows of EnergyPlus models are).
    pub fn new(poly: &[Vec3]) -> Self {
        let normal = area_vector(poly).normalized();
        let origin = poly[0];
        let u = poly[1].minus(poly[0]).normalized();
        let v = normal.cross(u);
        let outline: Vec<[f64; 2]> = poly
            .iter()
            .map(|p| {
                let d = p.minus(origin);
                [d.dot(u), d.dot(v)]
            })
            .collect();
        let area = polygon_area_2d(&outline).abs();
        Self { origin, u, v, normal, outline, area }
    }

    /// Projects `points` onto this plane along direction `sun` (unit vector towards the sun),
    /// writing (u, v) coordinates into `out`. Returns false if the sun is behind the plane or any
    /// point lies behind it (such a shade casts no shadow on the front face).
    pub fn project_along(&self, points: &[Vec3], sun: Vec3, out: &mut Vec<[f64; 2]>) -> bool {
        out.clear();
        let denom = sun.dot(self.normal);
        if denom <= 1e-9 {
            return false;
        }
        for p in points {
            let d = p.minus(self.origin);
            // Move the point along -sun until it reaches the plane.
            let t = d.dot(self.normal) / denom;
            // Points on the plane (an overhang's attached edge) project onto themselves.
            if t < -1e-9 {
                return false;
            }
            let q = d.minus(sun.scale(t));
            out.push([q.dot(self.u), q.dot(self.v)]);
        }
        true
    }
}

/// Signed area (positive when counter-clockwise).
pub fn polygon_area_2d(poly: &[[f64; 2]]) -> f64 {
    let mut a = 0.0;
    for (i, p) in poly.iter().enumerate() {
        let q = poly[(i + 1) % poly.len()];
        a += p[0] * q[1] - q[0] * p[1];
    }
    0.5 * a
}

/// Sutherland–Hodgman: clips `subject` by the convex polygon `clip` (counter-clockwise), using
/// `scratch` and `out` as buffers so that the per-step shading calculation allocates nothing.
pub fn clip_convex(subject: &[[f64; 2]], clip: &[[f64; 2]], scratch: &mut Vec<[f64; 2]>, out: &mut Vec<[f64; 2]>) {
    out.clear();
    out.extend_from_slice(subject);
    for (i, a) in clip.iter().enumerate() {
        let b = clip[(i + 1) % clip.len()];
        std::mem::swap(out, scratch);
        out.clear();
        if scratch.is_empty() {
            return;
        }
        let inside = |p: [f64; 2]| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0;
        for (j, &p) in scratch.iter().enumerate() {
            let q = scratch[(j + 1) % scratch.len()];
            let (pi, qi) = (inside(p), inside(q));
            if pi {
                out.push(p);
            }
            if pi != qi {
                // Intersection of segment p–q with the clip edge a–b.
                let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                let denom = dx * ey - dy * ex;
                if denom.abs() > 1e-15 {
                    let t = ((a[0] - p[0]) * ey - (a[1] - p[1]) * ex) / denom;
                    out.push([p[0] + t * dx, p[1] + t * dy]);
                }
            }
        }
    }
}

/// Orients a 2-D polygon counter-clockwise in place.
pub fn make_ccw(poly: &mut [[f64; 2]]) {
    if polygon_area_2d(poly) < 0.0 {
        poly.reverse();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect_south() -> Vec<Vec3> {
        // FRONT-1 of the 5-zone building: upper-left corner first, counter-clockwise seen from outside.
        vec![Vec3::new(0.0, 0.0, 2.4), Vec3::new(0.0, 0.0, 0.0), Vec3::new(30.5, 0.0, 0.0), Vec3::new(30.5, 0.0, 2.4)]
    }

    #[test]
    fn area_and_orientation_of_a_south_wall() {
        let p = rect_south();
        assert!((area(&p) - 73.2).abs() < 1e-9);
        let n = area_vector(&p).normalized();
        let (tilt, az) = tilt_azimuth(n);
        assert!((tilt - 90.0).abs() < 1e-9);
        assert!((az - 180.0).abs() < 1e-9);
        // With the building's north axis at 30°, the south wall faces 210° (as EnergyPlus reports).
        let (_, az) = tilt_azimuth(n.rotate_north_axis(30.0));
        assert!((az - 210.0).abs() < 1e-9, "{az}");
    }

    #[test]
    fn roof_and_floor_tilts() {
        let roof = [
            Vec3::new(0.0, 15.2, 3.0),
            Vec3::new(0.0, 0.0, 3.0),
            Vec3::new(30.5, 0.0, 3.0),
            Vec3::new(30.5, 15.2, 3.0),
        ];
        assert!((tilt_azimuth(area_vector(&roof).normalized()).0).abs() < 1e-9);
        let floor: Vec<Vec3> = roof.iter().rev().copied().collect();
        assert!((tilt_azimuth(area_vector(&floor).normalized()).0 - 180.0).abs() < 1e-9);
    }

    #[test]
    fn clipping_two_squares_gives_their_overlap() {
        let a = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        let b = [[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]];
        let (mut s, mut o) = (Vec::new(), Vec::new());
        clip_convex(&a, &b, &mut s, &mut o);
        assert!((polygon_area_2d(&o) - 1.0).abs() < 1e-12);
        let far = [[5.0, 5.0], [6.0, 5.0], [6.0, 6.0], [5.0, 6.0]];
        clip_convex(&a, &far, &mut s, &mut o);
        assert!(o.len() < 3 || polygon_area_2d(&o).abs() < 1e-12);
    }

    #[test]
    fn an_overhang_shades_the_top_of_a_window_with_the_sun_high_in_the_south() {
        // Window 1 m wide, 1 m tall (z 1..2) in the plane y = 0 facing −y; overhang 1 m deep at z = 2.
        let window =
            [Vec3::new(0.0, 0.0, 2.0), Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 2.0)];
        let frame = PlaneFrame::new(&window);
        let overhang = [
            Vec3::new(-5.0, -1.0, 2.0),
            Vec3::new(-5.0, 0.0, 2.0),
            Vec3::new(6.0, 0.0, 2.0),
            Vec3::new(6.0, -1.0, 2.0),
        ];
        // Sun due south (facing the window head-on) at 45° altitude: the shadow reaches 1 m down.
        let sun = Vec3::from_azimuth_altitude(180.0, 45.0);
        let mut proj = Vec::new();
        assert!(frame.project_along(&overhang, sun, &mut proj));
        make_ccw(&mut proj);
        let (mut s, mut o) = (Vec::new(), Vec::new());
        let mut outline = frame.outline.clone();
        make_ccw(&mut outline);
        clip_convex(&proj, &outline, &mut s, &mut o);
        let shaded = polygon_area_2d(&o).abs();
        assert!((shaded - 1.0).abs() < 1e-9, "{shaded}");
        // At 26.57° (tan = 0.5) only the top half is shaded.
        let sun = Vec3::from_azimuth_altitude(180.0, 0.5f64.atan().to_degrees());
        assert!(frame.project_along(&overhang, sun, &mut proj));
        make_ccw(&mut proj);
        clip_convex(&proj, &outline, &mut s, &mut o);
        assert!((polygon_area_2d(&o).abs() - 0.5).abs() < 1e-9);
    }
}
