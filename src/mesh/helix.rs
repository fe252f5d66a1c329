//! The tapered helical flagellum of SPEC §3: a tube of diameter d_f about the centreline
//!
//! ```text
//! p(ζ) = ( −(R_S + d_f) − ζ,  A(ζ) cos kζ,  A(ζ) sin kζ ),  A(ζ) = a (1 − exp(−K_E² ζ²)),
//! ζ ∈ [0, L],  L = n_λ · 2π/k,
//! ```
//!
//! closed by hemispherical caps of radius d_f/2 at both ends. With k > 0 the helix winds
//! anticlockwise about +x as ζ grows, i.e. it is a left-handed helix (like the normal
//! flagellum of E. coli).
//!
//! The tube is the set of points at distance r = d_f/2 from the centreline; it is
//! parametrized by (ζ, φ) ↦ p(ζ) + r (cos φ N(ζ) + sin φ B(ζ)) with a rotation-minimizing
//! normal frame (N, B) (double reflection, Wang et al., ACM TOG 27 (2008) 2), and the caps by
//! polar angle and φ. Rings are equally spaced in arc length, staggered by half a step, and
//! every node (vertices and mid-edge nodes, placed at the midpoint in these charts) lies
//! exactly on the surface.

use glam::DVec3;
use std::f64::consts::PI;

use super::{quadratic_from_triangles, Mesh};
use crate::error::{Error, Result};

/// Geometry and resolution of the flagellum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HelixParams {
    /// R_S, μm: the tube starts a distance d_f/2 behind the sphere of this radius.
    pub body_radius: f64,
    /// d_f, μm.
    pub diameter: f64,
    /// a, μm.
    pub amplitude: f64,
    /// 2π/k, μm.
    pub wavelength: f64,
    /// Number of wavelengths n_λ.
    pub wavelengths: f64,
    /// K_E, 1/μm.
    pub taper: f64,
    /// Vertices around the tube.
    pub around: usize,
    /// Segments along the tube (between end rings).
    pub along: usize,
    /// Vertex rings on each cap between its rim and its pole.
    pub cap_rings: usize,
}

impl Default for HelixParams {
    fn default() -> Self {
        HelixParams {
            body_radius: 0.6204,
            diameter: 0.16,
            amplitude: 0.4,
            wavelength: 2.9,
            wavelengths: 1.5,
            taper: 1.543,
            around: 6,
            along: 52,
            cap_rings: 1,
        }
    }
}

/// The helical centreline with its arc length table and rotation-minimizing frame.
#[derive(Clone, Debug)]
pub struct Centreline {
    pub params: HelixParams,
    zeta: Vec<f64>,
    arc: Vec<f64>,
    normal: Vec<DVec3>,
}

impl Centreline {
    const SAMPLES: usize = 8192;

    pub fn new(params: HelixParams) -> Self {
        let l = params.wavelengths * params.wavelength;
        let n = Self::SAMPLES;
        let zeta: Vec<f64> = (0..=n).map(|i| l * i as f64 / n as f64).collect();
        // Arc length by Simpson on each sample interval.
        let mut arc = vec![0.0; n + 1];
        let tmp = Centreline {
            params,
            zeta: Vec::new(),
            arc: Vec::new(),
            normal: Vec::new(),
        };
        for i in 0..n {
            let (a, b) = (zeta[i], zeta[i + 1]);
            let m = 0.5 * (a + b);
            let s = (tmp.dp(a).length() + 4.0 * tmp.dp(m).length() + tmp.dp(b).length()) * (b - a)
                / 6.0;
            arc[i + 1] = arc[i] + s;
        }
        // Rotation-minimizing frame by double reflection.
        let mut normal = vec![DVec3::ZERO; n + 1];
        let t0 = tmp.tangent(0.0);
        normal[0] = (DVec3::Y - t0 * t0.dot(DVec3::Y)).normalize();
        for i in 0..n {
            let (x0, x1) = (tmp.p(zeta[i]), tmp.p(zeta[i + 1]));
            let (t0, t1) = (tmp.tangent(zeta[i]), tmp.tangent(zeta[i + 1]));
            let v1 = x1 - x0;
            let c1 = v1.dot(v1);
            let r_l = normal[i] - v1 * (2.0 / c1 * v1.dot(normal[i]));
            let t_l = t0 - v1 * (2.0 / c1 * v1.dot(t0));
            let v2 = t1 - t_l;
            let c2 = v2.dot(v2);
            let mut r = if c2 > 1e-300 {
                r_l - v2 * (2.0 / c2 * v2.dot(r_l))
            } else {
                r_l
            };
            r = (r - t1 * t1.dot(r)).normalize();
            normal[i + 1] = r;
        }
        Centreline {
            params,
            zeta,
            arc,
            normal,
        }
    }

    /// L, the centreline's extent in ζ.
    pub fn length_param(&self) -> f64 {
        self.params.wavelengths * self.params.wavelength
    }

    /// Arc length of the centreline.
    pub fn arc_length(&self) -> f64 {
        *self.arc.last().expect("table is never empty")
    }

    fn k(&self) -> f64 {
        2.0 * PI / self.params.wavelength
    }

    fn amp(&self, z: f64) -> (f64, f64) {
        let (a, ke) = (self.params.amplitude, self.params.taper);
        let g = (-(ke * ke) * z * z).exp();
        (a * (1.0 - g), a * 2.0 * ke * ke * z * g)
    }

    /// p(ζ).
    pub fn p(&self, z: f64) -> DVec3 {
        let (a, _) = self.amp(z);
        let k = self.k();
        DVec3::new(
            -(self.params.body_radius + self.params.diameter) - z,
            a * (k * z).cos(),
            a * (k * z).sin(),
        )
    }

    /// dp/dζ.
    pub fn dp(&self, z: f64) -> DVec3 {
        let (a, da) = self.amp(z);
        let k = self.k();
        let (c, s) = ((k * z).cos(), (k * z).sin());
        DVec3::new(-1.0, da * c - a * k * s, da * s + a * k * c)
    }

    pub fn tangent(&self, z: f64) -> DVec3 {
        self.dp(z).normalize()
    }

    /// The orthonormal frame (T, N, B) at ζ.
    pub fn frame(&self, z: f64) -> (DVec3, DVec3, DVec3) {
        let l = self.length_param();
        let n = Self::SAMPLES;
        let x = (z / l * n as f64).clamp(0.0, n as f64);
        let i = (x.floor() as usize).min(n - 1);
        let f = x - i as f64;
        let t = self.tangent(z);
        let nn = self.normal[i] * (1.0 - f) + self.normal[i + 1] * f;
        let nn = (nn - t * t.dot(nn)).normalize();
        (t, nn, t.cross(nn))
    }

    /// ζ at arc length `s` (table inversion refined by Newton steps).
    pub(crate) fn zeta_at_arc(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.arc_length());
        let i = match self.arc.binary_search_by(|a| a.total_cmp(&s)) {
            Ok(i) => return self.zeta[i],
            Err(i) => i.clamp(1, self.arc.len() - 1) - 1,
        };
        let f = (s - self.arc[i]) / (self.arc[i + 1] - self.arc[i]);
        let mut z = self.zeta[i] + f * (self.zeta[i + 1] - self.zeta[i]);
        for _ in 0..3 {
            // s(z) ≈ arc[i] + ∫_{ζ_i}^{z} |p'| by one Simpson panel.
            let a = self.zeta[i];
            let m = 0.5 * (a + z);
            let si = self.arc[i]
                + (self.dp(a).length() + 4.0 * self.dp(m).length() + self.dp(z).length()) * (z - a)
                    / 6.0;
            z -= (si - s) / self.dp(z).length();
        }
        z
    }

    /// The smallest distance from `x` to the centreline segment ζ ∈ [0, L] (a scan and then
    /// golden-section refinement): the tube and its caps are exactly the points at distance r.
    pub fn distance(&self, x: DVec3) -> f64 {
        let l = self.length_param();
        let n = 2000;
        let d = |z: f64| (x - self.p(z)).length();
        let mut best = 0;
        for i in 0..=n {
            if d(l * i as f64 / n as f64) < d(l * best as f64 / n as f64) {
                best = i;
            }
        }
        let (mut a, mut b) = (
            l * (best.max(1) - 1) as f64 / n as f64,
            l * (best + 1).min(n) as f64 / n as f64,
        );
        let g = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..80 {
            let (c, e) = (b - g * (b - a), a + g * (b - a));
            if d(c) < d(e) {
                b = e;
            } else {
                a = c;
            }
        }
        d(0.5 * (a + b)).min(d(0.0)).min(d(l))
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Chart {
    Tube,
    StartCap,
    EndCap,
}

/// One ring of vertices: its stagger index and its coordinate in each chart it lies on.
struct Ring {
    stagger: f64,
    first: usize,
    /// ζ for tube rings; polar angle α for cap rings (π/2 on the rims).
    tube_zeta: Option<f64>,
    start_alpha: Option<f64>,
    end_alpha: Option<f64>,
}

/// Validates the helix parameters.
pub(crate) fn validate_params(p: &HelixParams) -> Result<()> {
    let pos = |name: &str, v: f64| -> Result<()> {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(Error::invalid(
                format!("flagellum {name}"),
                format!("{v}: expected a positive number"),
            ))
        }
    };
    pos("body radius", p.body_radius)?;
    pos("diameter", p.diameter)?;
    pos("wavelength", p.wavelength)?;
    pos("wavelengths", p.wavelengths)?;
    if !(p.amplitude.is_finite() && p.amplitude >= 0.0) {
        return Err(Error::invalid(
            "flagellum amplitude",
            format!("{}: expected a non-negative length", p.amplitude),
        ));
    }
    if !(p.taper.is_finite() && p.taper >= 0.0) {
        return Err(Error::invalid(
            "flagellum taper",
            format!("{}: expected a non-negative number", p.taper),
        ));
    }
    if p.around < 3 {
        return Err(Error::invalid(
            "flagellum resolution around",
            format!("{}: expected at least 3", p.around),
        ));
    }
    if p.along < 1 {
        return Err(Error::invalid(
            "flagellum resolution along",
            format!("{}: expected at least 1", p.along),
        ));
    }
    Ok(())
}

/// The tube and its two caps as charts: the point at chart coordinates (u, φ) — ζ along the
/// centreline on the tube, the polar angle α from the pole on a cap.
struct Surfaces {
    c: Centreline,
    r: f64,
    frames: [(DVec3, DVec3, DVec3, DVec3); 2],
}

impl Surfaces {
    fn new(params: &HelixParams) -> Self {
        let c = Centreline::new(*params);
        let l = c.length_param();
        let end = |z: f64| {
            let (_, n, b) = c.frame(z);
            (c.p(z), c.tangent(z), n, b)
        };
        let frames = [end(0.0), end(l)];
        Surfaces {
            c,
            r: 0.5 * params.diameter,
            frames,
        }
    }

    fn pos(&self, chart: Chart, u: f64, phi: f64) -> DVec3 {
        let r = self.r;
        match chart {
            Chart::Tube => {
                let (_, n, b) = self.c.frame(u);
                self.c.p(u) + (n * phi.cos() + b * phi.sin()) * r
            }
            Chart::StartCap => {
                let (p0, t0, n0, b0) = self.frames[0];
                p0 + ((n0 * phi.cos() + b0 * phi.sin()) * u.sin() - t0 * u.cos()) * r
            }
            Chart::EndCap => {
                let (pl, tl, nl, bl) = self.frames[1];
                pl + ((nl * phi.cos() + bl * phi.sin()) * u.sin() + tl * u.cos()) * r
            }
        }
    }
}

/// The rings of vertices from the start cap through the tube to the end cap (vertex 0 is the
/// start pole); returns them and the index of the end pole.
fn rings(params: &HelixParams, c: &Centreline) -> (Vec<Ring>, usize) {
    let (na, nz, nc) = (params.around, params.along, params.cap_rings);
    let l = c.length_param();
    let cap_alpha = |k: usize| 0.5 * PI * (1.0 - k as f64 / (nc + 1) as f64);
    let mut rings: Vec<Ring> = Vec::new();
    let mut first = 1; // vertex 0 is the start pole
    for k in (1..=nc).rev() {
        rings.push(Ring {
            stagger: -(k as f64),
            first,
            tube_zeta: None,
            start_alpha: Some(cap_alpha(k)),
            end_alpha: None,
        });
        first += na;
    }
    let s_total = c.arc_length();
    for i in 0..=nz {
        let z = c.zeta_at_arc(s_total * i as f64 / nz as f64);
        let z = if i == 0 {
            0.0
        } else if i == nz {
            l
        } else {
            z
        };
        rings.push(Ring {
            stagger: i as f64,
            first,
            tube_zeta: Some(z),
            start_alpha: (i == 0).then_some(0.5 * PI),
            end_alpha: (i == nz).then_some(0.5 * PI),
        });
        first += na;
    }
    for k in 1..=nc {
        rings.push(Ring {
            stagger: (nz + k) as f64,
            first,
            tube_zeta: None,
            start_alpha: None,
            end_alpha: Some(cap_alpha(k)),
        });
        first += na;
    }
    (rings, first)
}

impl Ring {
    /// φ of the ring's vertex `m` (fractional m between vertices).
    fn phi(&self, m: f64, around: usize) -> f64 {
        2.0 * PI * (m + 0.5 * self.stagger) / around as f64
    }

    /// The ring's coordinate in `chart`.
    fn coord(&self, chart: Chart) -> f64 {
        match chart {
            Chart::Tube => self.tube_zeta.expect("tube band between tube rings"),
            Chart::StartCap => self.start_alpha.expect("start cap band on its rings"),
            Chart::EndCap => self.end_alpha.expect("end cap band on its rings"),
        }
    }

    /// The chart the ring's vertices are placed on.
    fn own_chart(&self) -> Chart {
        if self.tube_zeta.is_some() {
            Chart::Tube
        } else if self.start_alpha.is_some() {
            Chart::StartCap
        } else {
            Chart::EndCap
        }
    }
}

/// The linear triangles between the rings (pole fans at both ends), each with its chart and
/// the chart coordinates of its corners; a pole corner has no φ of its own (NaN) and takes
/// the φ of the other end of an edge.
type CornerCharts = (Chart, [[f64; 2]; 3]);

fn triangles(rings: &[Ring], na: usize, end_pole: usize) -> (Vec<[usize; 3]>, Vec<CornerCharts>) {
    let mut tris: Vec<[usize; 3]> = Vec::new();
    let mut info: Vec<CornerCharts> = Vec::new();
    let id = |ring: &Ring, m: usize| ring.first + m % na;
    // start pole fan
    {
        let ring = &rings[0];
        let chart = Chart::StartCap; // ring 0 is a cap ring, or the tube's rim (α = π/2)
        let a = ring.coord(chart);
        for m in 0..na {
            tris.push([0, id(ring, m + 1), id(ring, m)]);
            info.push((
                chart,
                [
                    [0.0, f64::NAN],
                    [a, ring.phi((m + 1) as f64, na)],
                    [a, ring.phi(m as f64, na)],
                ],
            ));
        }
    }
    for w in rings.windows(2) {
        let (lo, up) = (&w[0], &w[1]);
        let chart = if lo.start_alpha.is_some() && lo.tube_zeta.is_none() {
            Chart::StartCap
        } else if up.end_alpha.is_some() && up.tube_zeta.is_none() {
            Chart::EndCap
        } else {
            Chart::Tube
        };
        let (cl, cu) = (lo.coord(chart), up.coord(chart));
        for m in 0..na {
            let (fm, fm1) = (m as f64, (m + 1) as f64);
            tris.push([id(lo, m), id(lo, m + 1), id(up, m)]);
            info.push((
                chart,
                [
                    [cl, lo.phi(fm, na)],
                    [cl, lo.phi(fm1, na)],
                    [cu, up.phi(fm, na)],
                ],
            ));
            tris.push([id(lo, m + 1), id(up, m + 1), id(up, m)]);
            info.push((
                chart,
                [
                    [cl, lo.phi(fm1, na)],
                    [cu, up.phi(fm1, na)],
                    [cu, up.phi(fm, na)],
                ],
            ));
        }
    }
    {
        let ring = rings.last().expect("at least two tube rings");
        let a = ring.coord(Chart::EndCap);
        for m in 0..na {
            tris.push([id(ring, m), id(ring, m + 1), end_pole]);
            info.push((
                Chart::EndCap,
                [
                    [a, ring.phi(m as f64, na)],
                    [a, ring.phi((m + 1) as f64, na)],
                    [0.0, f64::NAN],
                ],
            ));
        }
    }
    (tris, info)
}

/// The mesh with its elements turned so that their normals point out (positive volume).
fn outward(mesh: Mesh) -> Mesh {
    let (_, vol) = mesh.area_volume();
    if vol < 0.0 {
        Mesh {
            nodes: mesh.nodes,
            elements: mesh
                .elements
                .iter()
                .map(|e| [e[0], e[2], e[1], e[5], e[4], e[3]])
                .collect(),
            ..Default::default()
        }
    } else {
        mesh
    }
}

/// The flagellum mesh: `around`·(`along` + 1 + 2·`cap_rings`) + 2 vertices and twice as many
/// elements less four. Rings of vertices on the tube and its caps, linear triangles between
/// them, then the quadratic elements with their mid-side nodes on the true surface.
pub fn flagellum(params: &HelixParams) -> Result<Mesh> {
    validate_params(params)?;
    let surf = Surfaces::new(params);
    let na = params.around;
    let (rings, end_pole) = rings(params, &surf.c);
    let mut verts = vec![DVec3::ZERO; end_pole + 1];
    verts[0] = surf.pos(Chart::StartCap, 0.0, 0.0);
    verts[end_pole] = surf.pos(Chart::EndCap, 0.0, 0.0);
    for ring in &rings {
        let chart = ring.own_chart();
        for m in 0..na {
            verts[ring.first + m] = surf.pos(chart, ring.coord(chart), ring.phi(m as f64, na));
        }
    }
    let (tris, info) = triangles(&rings, na, end_pole);
    let mesh = quadratic_from_triangles(verts, &tris, |e, k| {
        let (chart, cc) = &info[e];
        let (a, b) = (cc[k], cc[(k + 1) % 3]);
        let phi = if a[1].is_nan() {
            b[1]
        } else if b[1].is_nan() {
            a[1]
        } else {
            0.5 * (a[1] + b[1])
        };
        surf.pos(*chart, 0.5 * (a[0] + b[0]), phi)
    });
    let mesh = outward(mesh);
    mesh.validate("flagellum generator")?;
    Ok(mesh)
}
