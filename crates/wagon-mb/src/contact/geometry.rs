//! Rigid contact geometry of a wheelset on two rails, tabulated against the lateral shift.
//!
//! For each lateral shift y of the wheelset centre (track frame, + left) the wheelset is rolled
//! and lowered until both wheels touch their rails (vertical-gap method on the cross-section
//! through the axle, exact for zero yaw). At that rigid position every wheel has a primary
//! contact (gap 0) and possibly a second one (tread + flange) with a positive vertical gap; the
//! elastic model of [`super::model`] adds penetration on top of these gaps.
//!
//! With a virtual penetration (`WheelsetSetup::virtual_penetration_m` > 0) each patch is not the
//! single point of smallest gap but the centroid of the region where the profiles would
//! interpenetrate if pressed together by that depth (Kik and Piotrowski's approximate non-Hertzian
//! contact: W. Kik, J. Piotrowski, "A fast, approximate method to calculate normal load at contact
//! between wheel and rail and creep forces during rolling", 2nd Mini Conference on Contact
//! Mechanics, Budapest 1996; J. Piotrowski, W. Kik, Vehicle System Dynamics 46 (2008) 27-48).
//! Each lateral strip of that region carries a load in proportion to (delta - gap)^(3/2) (the
//! strip's length grows as the square root of its interpenetration, its pressure as the
//! interpenetration), and the rolling radius, contact angle, curvatures and position of the patch
//! are the load-weighted means over the strips. Why: S1002 on UIC60 1:40 is nearly conformal on
//! the tread (the gap stays under 10 um across 15 mm of the centred wheel), so the point of
//! smallest gap jumps by 11 mm between two tread points at a lateral shift of about 0.2 mm, and
//! with it the rolling radius (+0.47 mm) and the contact angle (+40 mrad). A real patch there is
//! wider than the jump, so its resultant moves smoothly; the single-point table makes a wheelset
//! that rests near the jump oscillate across it.
//!
//! Yaw is left out of the tables: it moves the contact points ahead of or behind the axle by
//! about r·tanγ·ψ, which changes the rolling radii and angles at second order for the yaw angles
//! of a freight wagon in curves (|ψ| < 10 mrad); yaw enters the creepages and force directions.
//!
//! Profile frames are described in [`super::profile`]; the left wheel and rail use them as they
//! are (profile y → track y), the right ones mirrored (profile y → track -y).

use serde::{Deserialize, Serialize};

use super::profile::{Profile, ProfileKind};
use super::sampled::SampledProfile;
use super::{LEFT, RIGHT};
use crate::error::{Result, WagonError};

/// Track and wheelset dimensions the tables are built for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WheelsetSetup {
    /// Track gauge, m (1435 mm standard gauge, EN 13848-1).
    pub gauge_m: f64,
    /// Depth below the rail top at which the gauge is measured, m (14 mm, EN 13848-1).
    pub gauge_depth_m: f64,
    /// Rail inclination, rad (1:40, the European standard inclination: atan(1/40)).
    pub rail_inclination_rad: f64,
    /// Whether the rail profile file is already inclined (the benchmark's canted UIC60 is); if
    /// false, the inclination is applied to the profile here.
    pub rail_profile_inclined: bool,
    /// Flange-back (back-to-back) distance of the wheels, m (1360 mm, nominal EN 13260).
    pub back_to_back_m: f64,
    /// Lateral distance from the wheel's inner (flange back) face to its profile origin (the
    /// nominal running circle), m (70 mm for S1002, EN 13715).
    pub flange_back_offset_m: f64,
    /// Nominal rolling radius r0 at the profile origin, m (460 mm: the benchmark wheel, and the
    /// 920 mm new wheels of a Y25 wheelset).
    pub nominal_radius_m: f64,
    /// Half-width of the table in lateral shift, m (cut further where contact leaves a profile).
    pub table_half_width_m: f64,
    /// Step of the table in lateral shift, m.
    pub table_step_m: f64,
    /// Resampling step of the profiles, m.
    pub profile_step_m: f64,
    /// Virtual penetration of the approximate non-Hertzian patch, m (0: the rigid single-point
    /// geometry, as the Manchester benchmark defines it). Kik and Piotrowski take 0.55 of the
    /// elastic approach of the static wheel load; see the module notes.
    #[serde(default)]
    pub virtual_penetration_m: f64,
}

impl Default for WheelsetSetup {
    fn default() -> Self {
        Self {
            gauge_m: 1.435,
            gauge_depth_m: 0.014,
            rail_inclination_rad: (1.0f64 / 40.0).atan(),
            rail_profile_inclined: true,
            back_to_back_m: 1.360,
            flange_back_offset_m: 0.070,
            nominal_radius_m: 0.46,
            // Flange contact of S1002/UIC60 at 1435 mm starts near 6 mm; 20 mm reaches far up
            // the flange (beyond it the wheel has climbed).
            table_half_width_m: 0.020,
            // 0.05 mm: linear interpolation of the rolling radius then errs by < 1 µm on the
            // tread (see the geometry tests); the snap of the contact from the flange root to
            // the flank (near 6.25 mm for S1002/UIC60) is smeared over one step. 801 nodes.
            table_step_m: 5.0e-5,
            profile_step_m: 1.0e-4,
            // The rigid geometry: what the benchmark tables and CONTACT comparisons use. The
            // wagon builds its own table with the virtual penetration of its wheel load.
            virtual_penetration_m: 0.0,
        }
    }
}

impl WheelsetSetup {
    /// Checks that the numbers are physical.
    pub fn validate(&self) -> Result<()> {
        let pos = [
            ("gauge_m", self.gauge_m),
            ("gauge_depth_m", self.gauge_depth_m),
            ("back_to_back_m", self.back_to_back_m),
            ("nominal_radius_m", self.nominal_radius_m),
            ("table_half_width_m", self.table_half_width_m),
            ("table_step_m", self.table_step_m),
            ("profile_step_m", self.profile_step_m),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(WagonError::InvalidInput(format!(
                    "{name} must be finite and > 0, got {v}"
                )));
            }
        }
        if !(self.flange_back_offset_m.is_finite() && self.rail_inclination_rad.is_finite()) {
            return Err(WagonError::InvalidInput(
                "flange_back_offset_m / rail_inclination_rad must be finite".into(),
            ));
        }
        // 0.5 mm: several times the elastic approach of any wheel load a wagon puts on a rail.
        if !(self.virtual_penetration_m.is_finite()
            && (0.0..=5.0e-4).contains(&self.virtual_penetration_m))
        {
            return Err(WagonError::InvalidInput(format!(
                "virtual_penetration_m must be in [0, 0.5 mm], got {}",
                self.virtual_penetration_m
            )));
        }
        if self.rail_inclination_rad.abs() > 0.2 {
            return Err(WagonError::InvalidInput(format!(
                "rail_inclination_rad = {} is not a rail inclination (1:40 = 0.025)",
                self.rail_inclination_rad
            )));
        }
        if self.back_to_back_m >= self.gauge_m {
            return Err(WagonError::InvalidInput(format!(
                "back_to_back_m ({}) must be smaller than gauge_m ({})",
                self.back_to_back_m, self.gauge_m
            )));
        }
        if self.table_step_m > 0.05 * self.table_half_width_m || self.profile_step_m > 1e-3 {
            return Err(WagonError::InvalidInput(
                "table_step_m / profile_step_m too coarse".into(),
            ));
        }
        Ok(())
    }
}

/// One contact point of the rigid geometry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PatchGeometry {
    /// Whether this patch exists at this shift.
    pub present: bool,
    /// Vertical gap at the rigid position, m (0 for the primary contact of the wheel).
    pub gap_m: f64,
    /// Lateral position of the contact point relative to the wheelset centre, track frame, m.
    pub lateral_m: f64,
    /// Vertical position of the contact point relative to the wheelset centre, track frame, m.
    pub vertical_m: f64,
    /// Contact point on the wheel profile (profile y, m).
    pub wheel_y_m: f64,
    /// Contact point on the rail profile (profile y, m).
    pub rail_y_m: f64,
    /// Rolling radius, m.
    pub rolling_radius_m: f64,
    /// Contact angle in the track frame, rad (+ for the rail flank facing the track centre).
    pub contact_angle_rad: f64,
    /// Relative curvature along the rolling direction A = (1/2) cosγw / r, 1/m.
    pub curvature_long_per_m: f64,
    /// Relative curvature across it B = (1/2)(k_wheel + k_rail), 1/m (convex > 0; may be <= 0
    /// for a conformal contact, the Hertz stage then bounds it).
    pub curvature_lat_per_m: f64,
}

/// The rigid geometry at one lateral shift.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GeometryNode {
    /// Lateral shift of the wheelset centre, m.
    pub y_m: f64,
    /// Height of the wheelset centre above its centred position, m.
    pub z_m: f64,
    /// Roll of the wheelset, rad (+ lifts the left wheel).
    pub roll_rad: f64,
    /// Patches [wheel][0 = field-side (tread), 1 = flange-side].
    pub patches: [[PatchGeometry; 2]; 2],
    /// Which patch of each wheel is the primary (gap 0).
    pub primary: [usize; 2],
}

/// Tabulated rigid geometry against the lateral shift.
#[derive(Clone, Debug, PartialEq)]
pub struct GeometryTable {
    pub setup: WheelsetSetup,
    /// Nodes at y = y0 + i dy.
    pub nodes: Vec<GeometryNode>,
    pub y0_m: f64,
    pub dy_m: f64,
    /// Half the lateral distance between the two contact points of the centred wheelset, m.
    pub contact_half_distance_m: f64,
    /// Profile names, for messages.
    pub wheel_name: String,
    pub rail_name: String,
}

/// Geometry of the profiles placed on the track, used while building the table.
struct Placed {
    wheel: SampledProfile,
    rail: SampledProfile,
    /// Track y of the left wheel's profile origin in the wheelset frame.
    wheel_origin_m: f64,
    /// Track y of the left rail's profile origin.
    rail_origin_m: f64,
    r0: f64,
    /// Virtual penetration of the patches, m (0: single-point patches).
    virtual_penetration_m: f64,
}

const SIDE: [f64; 2] = [1.0, -1.0];

impl Placed {
    fn new(wheel: &Profile, rail: &Profile, s: &WheelsetSetup) -> Result<Self> {
        if wheel.kind != ProfileKind::Wheel {
            return Err(WagonError::InvalidInput(format!(
                "{} is not a wheel profile (type = 1)",
                wheel.name
            )));
        }
        if rail.kind != ProfileKind::Rail {
            return Err(WagonError::InvalidInput(format!(
                "{} is not a rail profile (type = 0)",
                rail.name
            )));
        }
        wheel.check_wheel_orientation()?;
        let rail_p = if s.rail_profile_inclined {
            rail.clone()
        } else {
            rail.inclined(s.rail_inclination_rad)
        };
        let wheel = SampledProfile::new(wheel, s.profile_step_m, 1.0)?;
        let mut rail = SampledProfile::new(&rail_p, s.profile_step_m, -1.0)?;
        // Vertical reference: the top of the (inclined) rail.
        let top = rail.z_m.iter().cloned().fold(f64::INFINITY, f64::min);
        rail.z_m.iter_mut().for_each(|z| *z -= top);
        let j_top = rail.z_m.iter().position(|&z| z == 0.0).unwrap_or(0);
        // Gauge point: first point at the gauge depth walking from the top to the gauge side (-y).
        let mut y_gauge = None;
        for j in (0..j_top).rev() {
            if rail.z_m[j] >= s.gauge_depth_m {
                let (za, zb) = (rail.z_m[j], rail.z_m[j + 1]);
                let w = (s.gauge_depth_m - zb) / (za - zb);
                y_gauge = Some(rail.y_at(j + 1) - w * s.profile_step_m);
                break;
            }
        }
        let y_gauge = y_gauge.ok_or_else(|| {
            WagonError::Geometry(format!(
                "{}: the rail profile does not reach {} mm below its top on the gauge side",
                rail_p.name,
                s.gauge_depth_m * 1e3
            ))
        })?;
        Ok(Self {
            wheel,
            rail,
            wheel_origin_m: 0.5 * s.back_to_back_m + s.flange_back_offset_m,
            rail_origin_m: 0.5 * s.gauge_m - y_gauge,
            r0: s.nominal_radius_m,
            virtual_penetration_m: s.virtual_penetration_m,
        })
    }

    /// Track-frame point of wheel grid node `j` of wheel `w` for shift `y` and roll (sin, cos).
    #[inline]
    fn wheel_point(
        &self,
        w: usize,
        wheel_y: f64,
        wheel_z: f64,
        y: f64,
        sc: (f64, f64),
    ) -> (f64, f64) {
        let yw = SIDE[w] * (self.wheel_origin_m + wheel_y);
        let zw = -(self.r0 + wheel_z);
        (y + yw * sc.1 - zw * sc.0, yw * sc.0 + zw * sc.1)
    }

    #[inline]
    fn rail_coordinate(&self, w: usize, y_track: f64) -> f64 {
        SIDE[w] * y_track - self.rail_origin_m
    }

    /// Vertical gaps of all wheel nodes of wheel `w` (axle centre at height 0), and the index of
    /// the smallest. Nodes over no rail get +inf.
    fn gaps(&self, w: usize, y: f64, roll: f64, out: &mut Vec<f64>) -> (f64, usize) {
        out.clear();
        let sc = roll.sin_cos();
        let (mut best, mut jbest) = (f64::INFINITY, 0);
        for j in 0..self.wheel.len() {
            let (yt, zt) = self.wheel_point(w, self.wheel.y_at(j), self.wheel.z_m[j], y, sc);
            let g = match self.rail.z(self.rail_coordinate(w, yt)) {
                Some(zr) => zt + zr, // rail surface at height -zr
                None => f64::INFINITY,
            };
            if g < best {
                best = g;
                jbest = j;
            }
            out.push(g);
        }
        (best, jbest)
    }
}

impl GeometryTable {
    /// Builds the table for `wheel` on `rail` (both in the profile frame of [`super::profile`]).
    pub fn build(wheel: &Profile, rail: &Profile, setup: &WheelsetSetup) -> Result<Self> {
        setup.validate()?;
        let placed = Placed::new(wheel, rail, setup)?;
        let n_half = (setup.table_half_width_m / setup.table_step_m).round() as i64;
        let mut scratch = [Vec::new(), Vec::new()];
        let centre = solve_node(&placed, 0.0, &mut scratch).ok_or_else(|| {
            WagonError::Geometry(format!(
                "{} and {} do not meet at the centred position (check gauge, back-to-back and the \
                 profile frames)",
                wheel.name, rail.name
            ))
        })?;
        let mut right_side = Vec::new(); // y < 0
        let mut left_side = Vec::new(); // y > 0
        for (dir, store) in [(-1i64, &mut right_side), (1, &mut left_side)] {
            for i in 1..=n_half {
                let y = (dir * i) as f64 * setup.table_step_m;
                match solve_node(&placed, y, &mut scratch) {
                    Some(node) => store.push(node),
                    None => break,
                }
            }
        }
        // A symmetric table: as far as both sides are valid.
        let n = right_side.len().min(left_side.len());
        if (n as f64) * setup.table_step_m < 0.003 {
            return Err(WagonError::Geometry(format!(
                "{} on {}: contact leaves the profiles within {:.1} mm of the centre",
                wheel.name,
                rail.name,
                n as f64 * setup.table_step_m * 1e3
            )));
        }
        let mut nodes: Vec<GeometryNode> = right_side[..n].iter().rev().cloned().collect();
        nodes.push(centre);
        nodes.extend_from_slice(&left_side[..n]);
        let (z_c, roll_c) = (centre.z_m, centre.roll_rad);
        for node in &mut nodes {
            node.z_m -= z_c;
            node.roll_rad -= roll_c;
        }
        let c = &centre.patches;
        let half = 0.5
            * (c[LEFT][centre.primary[LEFT]].lateral_m - c[RIGHT][centre.primary[RIGHT]].lateral_m);
        Ok(Self {
            setup: setup.clone(),
            y0_m: -(n as f64) * setup.table_step_m,
            dy_m: setup.table_step_m,
            nodes,
            contact_half_distance_m: half,
            wheel_name: wheel.name.clone(),
            rail_name: rail.name.clone(),
        })
    }

    /// The benchmark pair: S1002 on UIC60 inclined 1:40, default setup.
    pub fn s1002_uic60() -> Result<Self> {
        Self::build(
            &Profile::s1002(),
            &Profile::uic60_canted(),
            &WheelsetSetup::default(),
        )
    }

    /// Largest |y| covered, m.
    pub fn max_shift_m(&self) -> f64 {
        -self.y0_m
    }

    /// Node index and weight for y (clamped to the table).
    #[inline]
    pub fn locate(&self, y: f64) -> (usize, f64) {
        let t = ((y - self.y0_m) / self.dy_m).clamp(0.0, (self.nodes.len() - 1) as f64);
        let i = (t as usize).min(self.nodes.len() - 2);
        (i, t - i as f64)
    }

    /// Rolling radius of the primary contact of each wheel at shift y (linear interpolation), m.
    pub fn primary_radii(&self, y: f64) -> [f64; 2] {
        let (i, w) = self.locate(y);
        let (a, b) = (&self.nodes[i], &self.nodes[i + 1]);
        let r = |n: &GeometryNode, k: usize| n.patches[k][n.primary[k]].rolling_radius_m;
        [
            r(a, LEFT) + w * (r(b, LEFT) - r(a, LEFT)),
            r(a, RIGHT) + w * (r(b, RIGHT) - r(a, RIGHT)),
        ]
    }

    /// Rolling radius difference r_left - r_right at shift y, m.
    pub fn rolling_radius_difference(&self, y: f64) -> f64 {
        let r = self.primary_radii(y);
        r[LEFT] - r[RIGHT]
    }

    /// Smallest |y| at which a wheel has a second contact point or its primary contact angle
    /// exceeds `angle_rad`, searching towards + (`side` = 1) or - (`side` = -1); None if never.
    pub fn flange_contact_shift(&self, side: f64, angle_rad: f64) -> Option<f64> {
        let mid = self.nodes.len() / 2;
        let wheel = if side > 0.0 { LEFT } else { RIGHT };
        let range: Box<dyn Iterator<Item = usize>> = if side > 0.0 {
            Box::new(mid..self.nodes.len())
        } else {
            Box::new((0..=mid).rev())
        };
        for i in range {
            let n = &self.nodes[i];
            let p = &n.patches[wheel][n.primary[wheel]];
            if p.contact_angle_rad > angle_rad {
                return Some(n.y_m.abs());
            }
        }
        None
    }
}

/// Rigid position and contact points at shift y; None where a contact point reaches the edge of
/// a profile (the table ends there).
fn solve_node(p: &Placed, y: f64, scratch: &mut [Vec<f64>; 2]) -> Option<GeometryNode> {
    // Roll such that both wheels touch: f(roll) = d_left - d_right = 0, increasing in roll.
    let f = |roll: f64, s: &mut [Vec<f64>; 2]| {
        let (dl, _) = p.gaps(LEFT, y, roll, &mut s[0]);
        let (dr, _) = p.gaps(RIGHT, y, roll, &mut s[1]);
        dl - dr
    };
    let (mut lo, mut hi) = (-0.06, 0.06);
    let (mut flo, mut fhi) = (f(lo, scratch), f(hi, scratch));
    if !(flo < 0.0 && fhi > 0.0) {
        return None;
    }
    // Illinois false position: a handful of evaluations for this nearly linear function.
    let mut roll = 0.0;
    let mut side = 0;
    for _ in 0..100 {
        roll = (lo * fhi - hi * flo) / (fhi - flo);
        let fr = f(roll, scratch);
        if fr.abs() < 1e-13 || hi - lo < 1e-13 {
            break;
        }
        if fr < 0.0 {
            lo = roll;
            flo = fr;
            if side == -1 {
                fhi *= 0.5;
            }
            side = -1;
        } else {
            hi = roll;
            fhi = fr;
            if side == 1 {
                flo *= 0.5;
            }
            side = 1;
        }
    }
    let mut node = GeometryNode {
        y_m: y,
        roll_rad: roll,
        ..Default::default()
    };
    let sc = roll.sin_cos();
    let mut d = 0.0;
    for w in [LEFT, RIGHT] {
        let (dw, j0) = p.gaps(w, y, roll, &mut scratch[w]);
        d = dw;
        let g: Vec<f64> = scratch[w].iter().map(|v| v - dw).collect();
        let n = g.len();
        if j0 < 2 || j0 + 3 > n {
            return None;
        }
        // Two minima joined below the virtual penetration are one interpenetration region, so
        // one patch.
        let ridge_min = SECONDARY_RIDGE_M.max(p.virtual_penetration_m);
        let j1 = secondary_minimum(&g, j0, p.wheel.dy_m, ridge_min);
        // Each patch gathers its strips within its own valley of the gap function: up to the
        // ridge between the two minima when there are two.
        let mut found = [Some((j0, 0, n - 1)), None];
        if let Some(j1) = j1 {
            let (a, b) = (j0.min(j1), j0.max(j1));
            let ridge = a + argmax(&g[a..=b]);
            let (v0, v1) = if j0 < j1 {
                ((0, ridge), (ridge, n - 1))
            } else {
                ((ridge, n - 1), (0, ridge))
            };
            // Patch 0 = field side (larger wheel y), 1 = flange side.
            found = if j1 > j0 {
                [Some((j1, v1.0, v1.1)), Some((j0, v0.0, v0.1))]
            } else {
                [Some((j0, v0.0, v0.1)), Some((j1, v1.0, v1.1))]
            };
        }
        node.primary[w] = if found[0].map(|f| f.0) == Some(j0) {
            0
        } else {
            1
        };
        for (k, f) in found.iter().enumerate() {
            if let Some((j, lo, hi)) = *f {
                node.patches[w][k] = patch_at(p, w, y, sc, &g, j, (lo, hi))?;
            }
        }
    }
    node.z_m = -d;
    Some(node)
}

/// Smallest ridge between two minima of the gap function that makes them two patches of the
/// rigid geometry, m.
const SECONDARY_RIDGE_M: f64 = 1.0e-5;

/// Index of the largest value (the first of equals).
fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// A second local minimum of the gap function at least 3 mm from the primary, lowest within
/// ±1 mm, separated from it by a ridge of at least `ridge_min_m`, with a gap below 2 mm (beyond
/// that it never carries load).
fn secondary_minimum(g: &[f64], j0: usize, h: f64, ridge_min_m: f64) -> Option<usize> {
    let win = ((1.0e-3 / h).round() as usize).max(1);
    let sep = ((3.0e-3 / h).round() as usize).max(2);
    let mut best: Option<(usize, f64)> = None;
    for j in win..g.len().saturating_sub(win) {
        if j.abs_diff(j0) < sep || !(g[j] < 2.0e-3) {
            continue;
        }
        if g[j - win..=j + win].iter().any(|&v| v < g[j]) {
            continue;
        }
        let (a, b) = if j < j0 { (j, j0) } else { (j0, j) };
        let ridge = g[a..=b].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        if ridge < g[j] + ridge_min_m {
            continue;
        }
        if best.is_none_or(|(_, gb)| g[j] < gb) {
            best = Some((j, g[j]));
        }
    }
    best.map(|(j, _)| j)
}

/// Geometry of the contact at one point of a wheel profile.
#[derive(Clone, Copy, Default)]
struct PointGeometry {
    /// Track-frame position of the point (relative to the track centre line), m.
    y_m: f64,
    z_m: f64,
    wheel_y_m: f64,
    rail_y_m: f64,
    rolling_radius_m: f64,
    contact_angle_rad: f64,
    curvature_long_per_m: f64,
    curvature_lat_per_m: f64,
}

impl PointGeometry {
    fn scaled_add(&mut self, o: &PointGeometry, w: f64) {
        self.y_m += w * o.y_m;
        self.z_m += w * o.z_m;
        self.wheel_y_m += w * o.wheel_y_m;
        self.rail_y_m += w * o.rail_y_m;
        self.rolling_radius_m += w * o.rolling_radius_m;
        self.contact_angle_rad += w * o.contact_angle_rad;
        self.curvature_long_per_m += w * o.curvature_long_per_m;
        self.curvature_lat_per_m += w * o.curvature_lat_per_m;
    }
}

/// Geometry of wheel `w` touching its rail at wheel-profile coordinate `wy`; None off the rail
/// head.
fn point_at(p: &Placed, w: usize, y: f64, sc: (f64, f64), wy: f64) -> Option<PointGeometry> {
    let (wz, wdz, wd2z) = p.wheel.eval(wy)?;
    let (yt, zt) = p.wheel_point(w, wy, wz, y, sc);
    let ry = p.rail_coordinate(w, yt);
    // Edge of the rail grid: contact has run off the rail head.
    if ry < p.rail.y0_m + 2.0 * p.rail.dy_m || ry > p.rail.y_end() - 2.0 * p.rail.dy_m {
        return None;
    }
    let (_, rdz, rd2z) = p.rail.eval(ry)?;
    let roll = sc.0.atan2(sc.1);
    // Tangent slopes dZ/dY in the track frame.
    let wheel_angle = (-SIDE[w] * wdz).atan() + roll;
    let rail_angle = (-SIDE[w] * rdz).atan();
    let r = p.r0 + wz;
    let k_wheel = -wd2z / (1.0 + wdz * wdz).powf(1.5);
    let k_rail = rd2z / (1.0 + rdz * rdz).powf(1.5);
    Some(PointGeometry {
        y_m: yt,
        z_m: zt,
        wheel_y_m: wy,
        rail_y_m: ry,
        rolling_radius_m: r,
        contact_angle_rad: SIDE[w] * 0.5 * (wheel_angle + rail_angle),
        curvature_long_per_m: 0.5 / ((1.0 + wdz * wdz).sqrt() * r),
        curvature_lat_per_m: 0.5 * (k_wheel + k_rail),
    })
}

/// The patch of wheel `w` around the gap minimum at wheel node `j`, gathering strips within
/// `valley` (node range, inclusive) when the setup has a virtual penetration.
fn patch_at(
    p: &Placed,
    w: usize,
    y: f64,
    sc: (f64, f64),
    g: &[f64],
    j: usize,
    valley: (usize, usize),
) -> Option<PatchGeometry> {
    if j < 1 || j + 2 > g.len() || !g[j - 1].is_finite() || !g[j + 1].is_finite() {
        return None;
    }
    // Parabola through the three nodes around the minimum.
    let (gm, g0, gp) = (g[j - 1], g[j], g[j + 1]);
    let den = gm - 2.0 * g0 + gp;
    let t = if den > 1e-300 {
        (0.5 * (gm - gp) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    let gap = (g0 - 0.25 * (gm - gp) * t).max(0.0);
    let at_minimum = point_at(p, w, y, sc, p.wheel.y_at(j) + t * p.wheel.dy_m)?;
    let dv = p.virtual_penetration_m;
    let pt = if dv > 0.0 {
        // Strips of the interpenetration region within the valley, each weighted by its load
        // (dv - gap)^(3/2) (module notes). Lobes split by a ridge lower than the valley's edge
        // count too, so the patch does not jump when the deepest point moves between them.
        let depth = |k: usize| dv - (g[k] - gap);
        let (lo, hi) = valley;
        let mut sum = PointGeometry::default();
        let mut total = 0.0;
        for k in lo..=hi {
            let d = depth(k);
            if !(d > 0.0) {
                continue;
            }
            // A strip over the rail's edge carries nothing.
            if let Some(q) = point_at(p, w, y, sc, p.wheel.y_at(k)) {
                let wk = d * d.sqrt();
                sum.scaled_add(&q, wk);
                total += wk;
            }
        }
        if total > 0.0 {
            let mut mean = PointGeometry::default();
            mean.scaled_add(&sum, 1.0 / total);
            mean
        } else {
            at_minimum
        }
    } else {
        at_minimum
    };
    Some(PatchGeometry {
        present: true,
        gap_m: if g0 == 0.0 { 0.0 } else { gap },
        lateral_m: pt.y_m - y,
        vertical_m: pt.z_m,
        wheel_y_m: pt.wheel_y_m,
        rail_y_m: pt.rail_y_m,
        rolling_radius_m: pt.rolling_radius_m,
        contact_angle_rad: pt.contact_angle_rad,
        curvature_long_per_m: pt.curvature_long_per_m,
        curvature_lat_per_m: pt.curvature_lat_per_m,
    })
}
