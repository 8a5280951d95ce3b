//! Wagon parameters: plain data, read-only during a run. The documented defaults (with the source
//! of every value) live in `data/wagon_y25.toml`, embedded here; users change a copy of that file.

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};
use toml::{Table, Value};

use crate::error::{Result, WagonError};

/// The default parameter file (Y25 wagon of the paper), embedded at compile time.
pub const DEFAULT_PARAMETER_FILE: &str = include_str!("../../data/wagon_y25.toml");
/// Schema version of the parameter file this build reads.
pub const SCHEMA_VERSION: u32 = 2;

/// Largest accepted `secondary.max_bogie_yaw_rad`, rad: the model is one of small relative angles.
pub const MAX_BOGIE_YAW_LIMIT_RAD: f64 = 0.5;
/// Accepted total wagon masses, kg: an empty four-axle wagon (~20 t) with a wide margin down to
/// 1 t, up to 200 t (four axles at 50 t).
pub const WAGON_MASS_RANGE_KG: (f64, f64) = (1.0e3, 2.0e5);
/// Smallest accepted `carbody.half_length_m`, m (a 3 m vehicle).
pub const MIN_CARBODY_HALF_LENGTH_M: f64 = 1.5;

/// Carbody (two halves joined by a torsion spring).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Carbody {
    /// Mass of one half, kg.
    pub half_mass_kg: f64,
    /// Roll inertia of one half about its centre of gravity, kg m².
    pub half_ixx_kgm2: f64,
    /// Pitch inertia of one half, kg m².
    pub half_iyy_kgm2: f64,
    /// Yaw inertia of one half, kg m².
    pub half_izz_kgm2: f64,
    /// Longitudinal offset of each half's centre of gravity from the wagon centre, m.
    pub half_cog_offset_m: f64,
    /// Centre-of-gravity height above the rail, m.
    pub cog_height_m: f64,
    /// Torsional stiffness between the halves, N m/rad.
    pub torsional_stiffness_nm_per_rad: f64,
    /// Half distance between the coupler force points (front and rear buffer planes), m.
    pub half_length_m: f64,
    /// Height of the coupler forces above the rail, m.
    pub coupler_height_m: f64,
}

/// One bogie frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bogie {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Roll inertia, kg m².
    pub ixx_kgm2: f64,
    /// Pitch inertia, kg m².
    pub iyy_kgm2: f64,
    /// Yaw inertia, kg m².
    pub izz_kgm2: f64,
    /// Half the distance between the two bogie pivots, m.
    pub half_pivot_distance_m: f64,
    /// Half the bogie wheelbase, m.
    pub half_wheelbase_m: f64,
    /// Frame centre-of-gravity height above the rail, m.
    pub cog_height_m: f64,
}

/// One wheelset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wheelset {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Roll inertia, kg m².
    pub ixx_kgm2: f64,
    /// Spin (axle) inertia, kg m².
    pub iyy_kgm2: f64,
    /// Yaw inertia, kg m².
    pub izz_kgm2: f64,
    /// Nominal rolling radius, m (used for the layout and the simplified contact; the contact
    /// model reports its own).
    pub nominal_radius_m: f64,
    /// Half distance between the nominal contact points, m.
    pub contact_half_distance_m: f64,
    /// Vertical track damping under each wheel in contact, N s/m.
    pub track_damping_ns_per_m: f64,
    /// Lateral track damping at a wheel in flange contact, N s/m.
    pub track_lateral_damping_ns_per_m: f64,
    /// Virtual penetration of the profile contact's patches as a fraction of the elastic
    /// approach of the static wheel load on the centred wheelset (0: single-point contact
    /// geometry); see [`crate::contact::geometry`].
    #[serde(default = "default_virtual_penetration_factor")]
    pub contact_virtual_penetration_factor: f64,
}

/// Kik and Piotrowski's 0.55 (Vehicle System Dynamics 46 (2008) 27-48): the fraction of the
/// approach at which the interpenetration region has the area of the Hertz patch.
fn default_virtual_penetration_factor() -> f64 {
    0.55
}

/// One axle box (carried rigidly by its wheelset, except for the spin).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxleBox {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Roll inertia, kg m².
    pub ixx_kgm2: f64,
    /// Pitch inertia, kg m².
    pub iyy_kgm2: f64,
    /// Yaw inertia, kg m².
    pub izz_kgm2: f64,
    /// Lateral half distance between the two boxes of a wheelset, m.
    pub lateral_half_distance_m: f64,
}

/// Y25 primary suspension, per axle box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Primary {
    /// Vertical stiffness of the tare springs, N/m.
    pub tare_stiffness_n_per_m: f64,
    /// Vertical stiffness added by the load springs once engaged, N/m.
    pub load_stiffness_n_per_m: f64,
    /// Deflection at which the load springs engage, m.
    pub load_spring_clearance_m: f64,
    /// Inclination of the Lenoir link from the vertical, rad.
    pub lenoir_angle_rad: f64,
    /// Friction coefficient of the Lenoir friction block.
    pub lenoir_friction_coefficient: f64,
    /// Contact stiffness of the friction block before sliding, N/m.
    pub lenoir_contact_stiffness_n_per_m: f64,
    /// Pre-sliding damping of every friction element as a time constant (damping / contact
    /// stiffness), s.
    pub presliding_time_constant_s: f64,
    /// Relaxation time of the sticking Lenoir friction shoes under running vibration, s (0: a
    /// perfectly still contact that holds its force for ever); see
    /// [`crate::vehicle::elements::relax_anchor`].
    pub friction_relaxation_time_s: f64,
    /// Lateral stiffness, N/m.
    pub lateral_stiffness_n_per_m: f64,
    /// Lateral clearance to the guide stops, m.
    pub lateral_clearance_m: f64,
    /// Lateral stop stiffness, N/m.
    pub lateral_stop_stiffness_n_per_m: f64,
    /// Longitudinal stiffness of a box held on its guide by the Lenoir shoe (guide faces and
    /// frame), N/m; see [`crate::vehicle::elements::guided_box_force`].
    pub longitudinal_guide_stiffness_n_per_m: f64,
    /// Longitudinal stiffness of a box off its guide (link and spring-nest shear), N/m.
    pub longitudinal_stiffness_n_per_m: f64,
    /// Longitudinal play of the box between its guide and the stop on the other side, m.
    pub longitudinal_clearance_m: f64,
    /// Longitudinal stop stiffness, N/m.
    pub longitudinal_stop_stiffness_n_per_m: f64,
}

/// Secondary suspension: centre bowl and side bearers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Secondary {
    /// Bowl height above the rail, m.
    pub bowl_height_m: f64,
    /// Bowl radius, m.
    pub bowl_radius_m: f64,
    /// Vertical (unilateral) bowl stiffness, N/m.
    pub bowl_vertical_stiffness_n_per_m: f64,
    /// Lateral bowl stiffness, N/m.
    pub bowl_lateral_stiffness_n_per_m: f64,
    /// Rocking stiffness of the bowl (roll and pitch), N m/rad.
    pub bowl_rocking_stiffness_nm_per_rad: f64,
    /// Bowl yaw friction coefficient.
    pub bowl_friction_coefficient: f64,
    /// Torsional contact stiffness of the bowl before sliding, N m/rad.
    pub bowl_yaw_contact_stiffness_nm_per_rad: f64,
    /// Lateral half distance between side bearers, m.
    pub side_bearer_half_distance_m: f64,
    /// Side bearer height above the rail, m.
    pub side_bearer_height_m: f64,
    /// Side bearer preload at nominal position, N.
    pub side_bearer_preload_n: f64,
    /// Side bearer spring stiffness, N/m.
    pub side_bearer_stiffness_n_per_m: f64,
    /// Side bearer travel from nominal position to the solid stop, m.
    pub side_bearer_travel_m: f64,
    /// Stop stiffness, N/m.
    pub side_bearer_stop_stiffness_n_per_m: f64,
    /// Side bearer friction coefficient.
    pub side_bearer_friction_coefficient: f64,
    /// Tangential contact stiffness of a side bearer before sliding, N/m.
    pub side_bearer_contact_stiffness_n_per_m: f64,
    /// Largest bogie rotation against the carbody, rad; beyond it the wagon cannot pass.
    pub max_bogie_yaw_rad: f64,
    /// Relaxation time of the sticking centre-bowl and side-bearer friction contacts, s (0:
    /// none); see [`crate::vehicle::elements::relax_anchor`].
    pub friction_relaxation_time_s: f64,
}

/// Longitudinal motion options.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Longitudinal {
    /// Free running (speed from the force balance) or prescribed speed.
    pub free: bool,
    /// Apply the ordinary running resistance of paper eq. 5 in free running.
    pub ordinary_resistance: bool,
}

/// Parameters of the simplified (conical wheel, Kalker-linear) contact model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimplifiedContactParams {
    /// Equivalent conicity (-).
    pub equivalent_conicity: f64,
    /// Contact angle of the tread contact, rad.
    pub tread_contact_angle_rad: f64,
    /// Lateral shift to flange contact, m.
    pub flange_clearance_m: f64,
    /// Lateral flange stiffness, N/m.
    pub flange_stiffness_n_per_m: f64,
    /// Flange contact angle, rad.
    pub flange_angle_rad: f64,
    /// Lateral shift at which the flange has climbed, m.
    pub max_lateral_shift_m: f64,
    /// Hertz coefficient C of N = C delta^1.5, N/m^1.5.
    pub hertz_coefficient_n_per_m1_5: f64,
    /// Contact ellipse area a*b at the reference load, m².
    pub reference_patch_area_m2: f64,
    /// Reference load for the patch area, N.
    pub reference_load_n: f64,
    /// Kalker coefficient C11.
    pub c11: f64,
    /// Kalker coefficient C22.
    pub c22: f64,
    /// Shear modulus, Pa.
    pub shear_modulus_pa: f64,
    /// Friction coefficient.
    pub friction_coefficient: f64,
}

/// All parameters of the wagon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WagonParams {
    /// Schema version of the file ([`SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// Carbody.
    pub carbody: Carbody,
    /// Bogie frames.
    pub bogie: Bogie,
    /// Wheelsets.
    pub wheelset: Wheelset,
    /// Axle boxes.
    pub axle_box: AxleBox,
    /// Primary suspension (per axle box).
    pub primary: Primary,
    /// Secondary suspension (per bogie).
    pub secondary: Secondary,
    /// Longitudinal motion.
    pub longitudinal: Longitudinal,
    /// Simplified contact model.
    pub simplified_contact: SimplifiedContactParams,
}

impl Default for WagonParams {
    /// The documented Y25 wagon of `data/wagon_y25.toml`.
    fn default() -> Self {
        // The embedded file is checked by the tests; failing here is a build defect.
        Self::from_toml_str(DEFAULT_PARAMETER_FILE, "wagon_y25.toml")
            .expect("embedded default parameter file is valid")
    }
}

impl WagonParams {
    /// Parses and validates a TOML parameter file's contents; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self> {
        let p: WagonParams = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|sp| text[..sp.start.min(text.len())].lines().count().max(1))
                .unwrap_or(0);
            WagonError::MalformedFile {
                file: file.to_string(),
                line,
                message: e.message().to_string(),
            }
        })?;
        p.validate()?;
        Ok(p)
    }

    /// Reads a parameter file.
    pub fn from_file(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| WagonError::Unreadable {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The parameters as TOML text.
    pub fn to_toml_string(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| WagonError::InvalidInput(e.to_string()))
    }

    /// Total mass of the wagon (2 halves, 2 frames, 4 wheelsets, 8 axle boxes), kg.
    pub fn total_mass_kg(&self) -> f64 {
        2.0 * self.carbody.half_mass_kg
            + 2.0 * self.bogie.mass_kg
            + 4.0 * self.wheelset.mass_kg
            + 8.0 * self.axle_box.mass_kg
    }

    /// The parameters as an in-memory tree of sections (`section -> name -> value`), in the
    /// order of the fields: the layout of the parameter file, without going through its text.
    /// Floats stay floats (NaN and infinities included), `schema_version` an integer and the
    /// switches booleans.
    pub fn to_table(&self) -> Result<Table> {
        match Value::try_from(self) {
            Ok(Value::Table(t)) => Ok(t),
            Ok(other) => Err(WagonError::InvalidInput(format!(
                "wagon parameters serialise to a {}, not a table",
                other.type_str()
            ))),
            Err(e) => Err(WagonError::InvalidInput(format!(
                "wagon parameters cannot be serialised: {e}"
            ))),
        }
    }

    /// Builds and validates the parameters from a complete tree in the layout of
    /// [`Self::to_table`] (every field present, except those the file may leave out). Unknown
    /// names and values of the wrong type are errors naming the parameter (`section.name`); an
    /// integer given for a float parameter is taken as that float.
    pub fn from_table(mut table: Table) -> Result<Self> {
        conform(schema(), &mut table, "")?;
        Self::from_conformed(table)
    }

    /// A validated copy with the values of `overrides` (`section -> name -> value`, any subset)
    /// replaced and all others kept bit for bit. Unknown sections or names and values of the
    /// wrong type are errors naming them; an integer given for a float parameter is taken as
    /// that float.
    pub fn with_overrides(&self, mut overrides: Table) -> Result<Self> {
        let mut tree = self.to_table()?;
        // Only whole sections are overridden: `schema_version` describes the file, not the wagon.
        for (name, section) in &overrides {
            if !matches!(tree.get(name), Some(Value::Table(_))) {
                return Err(WagonError::InvalidInput(format!(
                    "unknown parameter section '{name}'"
                )));
            }
            if !section.is_table() {
                return Err(WagonError::InvalidInput(format!(
                    "parameter section {name} must be a table of named values, got {}",
                    describe(section)
                )));
            }
        }
        conform(&tree, &mut overrides, "")?;
        merge(&mut tree, overrides);
        Self::from_conformed(tree)
    }

    /// Deserialises a tree that [`conform`] accepted, then validates it.
    fn from_conformed(table: Table) -> Result<Self> {
        let p: WagonParams = Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| {
                WagonError::InvalidInput(format!("malformed wagon parameters: {}", e.message()))
            })?;
        p.validate()?;
        Ok(p)
    }

    /// Checks every value is finite and in its physical range.
    pub fn validate(&self) -> Result<()> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(WagonError::InvalidInput(format!(
                "parameter file schema_version {} is not supported (expected {SCHEMA_VERSION})",
                self.schema_version
            )));
        }
        let c = &self.carbody;
        let b = &self.bogie;
        let w = &self.wheelset;
        let a = &self.axle_box;
        let p = &self.primary;
        let s = &self.secondary;
        let k = &self.simplified_contact;
        let positive = [
            ("carbody.half_mass_kg", c.half_mass_kg),
            ("carbody.half_ixx_kgm2", c.half_ixx_kgm2),
            ("carbody.half_iyy_kgm2", c.half_iyy_kgm2),
            ("carbody.half_izz_kgm2", c.half_izz_kgm2),
            ("carbody.cog_height_m", c.cog_height_m),
            (
                "carbody.torsional_stiffness_nm_per_rad",
                c.torsional_stiffness_nm_per_rad,
            ),
            ("carbody.half_length_m", c.half_length_m),
            ("carbody.coupler_height_m", c.coupler_height_m),
            ("bogie.mass_kg", b.mass_kg),
            ("bogie.ixx_kgm2", b.ixx_kgm2),
            ("bogie.iyy_kgm2", b.iyy_kgm2),
            ("bogie.izz_kgm2", b.izz_kgm2),
            ("bogie.half_pivot_distance_m", b.half_pivot_distance_m),
            ("bogie.half_wheelbase_m", b.half_wheelbase_m),
            ("bogie.cog_height_m", b.cog_height_m),
            ("wheelset.mass_kg", w.mass_kg),
            ("wheelset.ixx_kgm2", w.ixx_kgm2),
            ("wheelset.iyy_kgm2", w.iyy_kgm2),
            ("wheelset.izz_kgm2", w.izz_kgm2),
            ("wheelset.nominal_radius_m", w.nominal_radius_m),
            (
                "wheelset.contact_half_distance_m",
                w.contact_half_distance_m,
            ),
            ("axle_box.mass_kg", a.mass_kg),
            (
                "axle_box.lateral_half_distance_m",
                a.lateral_half_distance_m,
            ),
            ("primary.tare_stiffness_n_per_m", p.tare_stiffness_n_per_m),
            (
                "primary.lenoir_contact_stiffness_n_per_m",
                p.lenoir_contact_stiffness_n_per_m,
            ),
            (
                "primary.presliding_time_constant_s",
                p.presliding_time_constant_s,
            ),
            (
                "primary.lateral_stiffness_n_per_m",
                p.lateral_stiffness_n_per_m,
            ),
            (
                "primary.lateral_stop_stiffness_n_per_m",
                p.lateral_stop_stiffness_n_per_m,
            ),
            (
                "primary.longitudinal_guide_stiffness_n_per_m",
                p.longitudinal_guide_stiffness_n_per_m,
            ),
            (
                "primary.longitudinal_stiffness_n_per_m",
                p.longitudinal_stiffness_n_per_m,
            ),
            (
                "primary.longitudinal_stop_stiffness_n_per_m",
                p.longitudinal_stop_stiffness_n_per_m,
            ),
            ("secondary.bowl_height_m", s.bowl_height_m),
            ("secondary.bowl_radius_m", s.bowl_radius_m),
            (
                "secondary.bowl_vertical_stiffness_n_per_m",
                s.bowl_vertical_stiffness_n_per_m,
            ),
            (
                "secondary.bowl_lateral_stiffness_n_per_m",
                s.bowl_lateral_stiffness_n_per_m,
            ),
            (
                "secondary.bowl_rocking_stiffness_nm_per_rad",
                s.bowl_rocking_stiffness_nm_per_rad,
            ),
            (
                "secondary.bowl_yaw_contact_stiffness_nm_per_rad",
                s.bowl_yaw_contact_stiffness_nm_per_rad,
            ),
            (
                "secondary.side_bearer_half_distance_m",
                s.side_bearer_half_distance_m,
            ),
            ("secondary.side_bearer_height_m", s.side_bearer_height_m),
            (
                "secondary.side_bearer_stiffness_n_per_m",
                s.side_bearer_stiffness_n_per_m,
            ),
            (
                "secondary.side_bearer_stop_stiffness_n_per_m",
                s.side_bearer_stop_stiffness_n_per_m,
            ),
            (
                "secondary.side_bearer_contact_stiffness_n_per_m",
                s.side_bearer_contact_stiffness_n_per_m,
            ),
            ("secondary.max_bogie_yaw_rad", s.max_bogie_yaw_rad),
            (
                "simplified_contact.flange_stiffness_n_per_m",
                k.flange_stiffness_n_per_m,
            ),
            ("simplified_contact.flange_angle_rad", k.flange_angle_rad),
            (
                "simplified_contact.max_lateral_shift_m",
                k.max_lateral_shift_m,
            ),
            (
                "simplified_contact.hertz_coefficient_n_per_m1_5",
                k.hertz_coefficient_n_per_m1_5,
            ),
            (
                "simplified_contact.reference_patch_area_m2",
                k.reference_patch_area_m2,
            ),
            ("simplified_contact.reference_load_n", k.reference_load_n),
            ("simplified_contact.c11", k.c11),
            ("simplified_contact.c22", k.c22),
            ("simplified_contact.shear_modulus_pa", k.shear_modulus_pa),
            (
                "simplified_contact.friction_coefficient",
                k.friction_coefficient,
            ),
        ];
        // Every float field is in `positive` or `non_negative` (the test
        // `every_float_field_must_be_finite` walks all of them): NaN and infinities, which a TOML
        // file (`nan`, `inf`) or a tree from a caller can carry, are never parameters.
        for (name, v) in positive {
            non_finite(name, v)?;
            if !(v.is_finite() && v > 0.0) {
                return Err(WagonError::InvalidInput(format!(
                    "{name} must be finite and > 0, got {v}"
                )));
            }
        }
        let non_negative = [
            ("carbody.half_cog_offset_m", c.half_cog_offset_m),
            ("wheelset.track_damping_ns_per_m", w.track_damping_ns_per_m),
            (
                "wheelset.track_lateral_damping_ns_per_m",
                w.track_lateral_damping_ns_per_m,
            ),
            (
                "wheelset.contact_virtual_penetration_factor",
                w.contact_virtual_penetration_factor,
            ),
            ("axle_box.ixx_kgm2", a.ixx_kgm2),
            ("axle_box.iyy_kgm2", a.iyy_kgm2),
            ("axle_box.izz_kgm2", a.izz_kgm2),
            ("primary.load_stiffness_n_per_m", p.load_stiffness_n_per_m),
            ("primary.load_spring_clearance_m", p.load_spring_clearance_m),
            ("primary.lenoir_angle_rad", p.lenoir_angle_rad),
            (
                "primary.lenoir_friction_coefficient",
                p.lenoir_friction_coefficient,
            ),
            (
                "primary.friction_relaxation_time_s",
                p.friction_relaxation_time_s,
            ),
            ("primary.lateral_clearance_m", p.lateral_clearance_m),
            (
                "primary.longitudinal_clearance_m",
                p.longitudinal_clearance_m,
            ),
            (
                "secondary.bowl_friction_coefficient",
                s.bowl_friction_coefficient,
            ),
            (
                "secondary.friction_relaxation_time_s",
                s.friction_relaxation_time_s,
            ),
            ("secondary.side_bearer_preload_n", s.side_bearer_preload_n),
            ("secondary.side_bearer_travel_m", s.side_bearer_travel_m),
            (
                "secondary.side_bearer_friction_coefficient",
                s.side_bearer_friction_coefficient,
            ),
            (
                "simplified_contact.equivalent_conicity",
                k.equivalent_conicity,
            ),
            (
                "simplified_contact.tread_contact_angle_rad",
                k.tread_contact_angle_rad,
            ),
            (
                "simplified_contact.flange_clearance_m",
                k.flange_clearance_m,
            ),
        ];
        for (name, v) in non_negative {
            non_finite(name, v)?;
            if !(v.is_finite() && v >= 0.0) {
                return Err(WagonError::InvalidInput(format!(
                    "{name} must be finite and >= 0, got {v}"
                )));
            }
        }
        // The model is one of small relative angles (module docs of `model`): a bogie that turns
        // by more than 0.5 rad against its carbody is far outside it, whatever the file says.
        if s.max_bogie_yaw_rad > MAX_BOGIE_YAW_LIMIT_RAD {
            return Err(WagonError::InvalidInput(format!(
                "secondary.max_bogie_yaw_rad must be at most {MAX_BOGIE_YAW_LIMIT_RAD} rad (the model assumes small angles), got {}",
                s.max_bogie_yaw_rad
            )));
        }
        let total = self.total_mass_kg();
        if !(WAGON_MASS_RANGE_KG.0..=WAGON_MASS_RANGE_KG.1).contains(&total) {
            return Err(WagonError::InvalidInput(format!(
                "the wagon's total mass {total} kg is not a freight wagon's (expected {:.0} to {:.0} kg)",
                WAGON_MASS_RANGE_KG.0, WAGON_MASS_RANGE_KG.1
            )));
        }
        if c.half_length_m < MIN_CARBODY_HALF_LENGTH_M {
            return Err(WagonError::InvalidInput(format!(
                "carbody.half_length_m must be at least {MIN_CARBODY_HALF_LENGTH_M} m, got {}",
                c.half_length_m
            )));
        }
        if p.lenoir_angle_rad >= std::f64::consts::FRAC_PI_2 {
            return Err(WagonError::InvalidInput(
                "primary.lenoir_angle_rad must be below pi/2".into(),
            ));
        }
        if b.half_pivot_distance_m + b.half_wheelbase_m > c.half_length_m + 2.0 {
            return Err(WagonError::InvalidInput(
                "bogie.half_pivot_distance_m + half_wheelbase_m lies far outside the carbody"
                    .into(),
            ));
        }
        if k.max_lateral_shift_m <= k.flange_clearance_m {
            return Err(WagonError::InvalidInput(
                "simplified_contact.max_lateral_shift_m must exceed flange_clearance_m".into(),
            ));
        }
        // Above the full approach the region is wider than any patch the wheel load makes.
        if w.contact_virtual_penetration_factor > 1.0 {
            return Err(WagonError::InvalidInput(format!(
                "wheelset.contact_virtual_penetration_factor must be in [0, 1], got {}",
                w.contact_virtual_penetration_factor
            )));
        }
        Ok(())
    }
}

/// The tree of the default parameters: the names and value types [`WagonParams::from_table`]
/// accepts.
fn schema() -> &'static Table {
    static SCHEMA: OnceLock<Table> = OnceLock::new();
    SCHEMA.get_or_init(|| {
        // The embedded file is checked by the tests; failing here is a build defect.
        WagonParams::default()
            .to_table()
            .expect("default parameters serialise")
    })
}

/// `path.key`, or `key` at the top.
fn dotted(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

/// A float as the parameter file writes it (`nan`, `inf`, `-inf`, else Rust's shortest form).
fn float_text(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v}")
    }
}

/// A value for an error message: its type and, for a scalar, the value.
fn describe(v: &Value) -> String {
    match v {
        Value::Float(f) => format!("float {}", float_text(*f)),
        Value::Integer(i) => format!("integer {i}"),
        Value::Boolean(b) => format!("boolean {b}"),
        Value::String(s) => format!("string {s:?}"),
        other => other.type_str().to_string(),
    }
}

/// What a value of the type of `v` is called in an error message.
fn expected(v: &Value) -> &'static str {
    match v {
        Value::Float(_) => "a number",
        Value::Integer(_) => "an integer",
        Value::Boolean(_) => "a boolean (true or false)",
        Value::String(_) => "a string",
        Value::Table(_) => "a table of named values",
        Value::Array(_) => "an array",
        Value::Datetime(_) => "a date",
    }
}

/// Checks that every name in `given` is in `template` (same layout) and every value has the
/// template's type, recursing into tables; integers given where the template has a float become
/// that float (a mass written `30000` rather than `30000.0`). `path` is the dotted name of
/// `given` (empty at the top). Errors name the parameter.
fn conform(template: &Table, given: &mut Table, path: &str) -> Result<()> {
    for (key, value) in given.iter_mut() {
        let name = dotted(path, key);
        let Some(want) = template.get(key) else {
            return Err(WagonError::InvalidInput(
                if path.is_empty() && value.is_table() {
                    format!("unknown parameter section '{key}'")
                } else {
                    format!("unknown parameter {name}")
                },
            ));
        };
        match (want, &mut *value) {
            (Value::Table(t), Value::Table(g)) => conform(t, g, &name)?,
            (Value::Float(_), Value::Integer(i)) => {
                let f = *i as f64;
                *value = Value::Float(f);
            }
            (w, g) if std::mem::discriminant(w) == std::mem::discriminant(g) => {}
            (w, g) => {
                return Err(WagonError::InvalidInput(format!(
                    "{name} must be {}, got {}",
                    expected(w),
                    describe(g)
                )))
            }
        }
    }
    Ok(())
}

/// Writes the values of `given` over those of `base`, recursing into tables (positions of
/// existing names are kept).
fn merge(base: &mut Table, given: Table) {
    for (key, value) in given {
        match (base.get_mut(&key), value) {
            (Some(Value::Table(b)), Value::Table(g)) => merge(b, g),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

/// The error of a NaN or infinite `v` for the parameter `name` (`section.name`).
fn non_finite(name: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(WagonError::InvalidInput(format!(
            "{name} = {} must be a finite number",
            float_text(v)
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_file_is_valid_and_totals_90_t() {
        let p = WagonParams::default();
        assert!((p.total_mass_kg() - 90_000.0).abs() < 1e-6);
    }

    #[test]
    fn round_trip_and_errors() {
        let p = WagonParams::default();
        let text = p.to_toml_string().unwrap();
        assert_eq!(WagonParams::from_toml_str(&text, "x").unwrap(), p);
        let bad = DEFAULT_PARAMETER_FILE.replace("half_mass_kg = 40710.0", "half_mass_kg = -1.0");
        assert!(matches!(
            WagonParams::from_toml_str(&bad, "x"),
            Err(WagonError::InvalidInput(_))
        ));
        let bad =
            DEFAULT_PARAMETER_FILE.replace("max_bogie_yaw_rad = 0.25", "max_bogie_yaw_rad = 3.14");
        assert!(matches!(
            WagonParams::from_toml_str(&bad, "x"),
            Err(WagonError::InvalidInput(_))
        ));
        let mut light = p.clone();
        (
            light.carbody.half_mass_kg,
            light.bogie.mass_kg,
            light.wheelset.mass_kg,
            light.axle_box.mass_kg,
        ) = (0.1, 0.1, 0.1, 0.1);
        assert!(
            matches!(light.validate(), Err(WagonError::InvalidInput(m)) if m.contains("total mass"))
        );
        let mut short = p.clone();
        short.carbody.half_length_m = 0.05;
        assert!(short.validate().is_err());
        let bad = DEFAULT_PARAMETER_FILE.replace("half_mass_kg = 40710.0", "half_mass_kg = \"a\"");
        match WagonParams::from_toml_str(&bad, "f.toml") {
            Err(WagonError::MalformedFile { file, line, .. }) => {
                assert_eq!(file, "f.toml");
                assert!(line > 10);
            }
            other => panic!("expected MalformedFile, got {other:?}"),
        }
    }

    /// `section -> name -> value` from TOML text (the overrides of the tests).
    fn table(text: &str) -> Table {
        toml::from_str(text).unwrap()
    }

    fn message(r: Result<WagonParams>) -> String {
        match r {
            Err(WagonError::InvalidInput(m)) => m,
            other => panic!("expected InvalidInput, got {other:?}"),
        }
    }

    #[test]
    fn the_tree_keeps_the_field_order_and_round_trips() {
        let p = WagonParams::default();
        let tree = p.to_table().unwrap();
        let sections: Vec<&str> = tree.keys().map(String::as_str).collect();
        assert_eq!(
            sections,
            [
                "schema_version",
                "carbody",
                "bogie",
                "wheelset",
                "axle_box",
                "primary",
                "secondary",
                "longitudinal",
                "simplified_contact"
            ]
        );
        let carbody: Vec<&str> = tree["carbody"]
            .as_table()
            .unwrap()
            .keys()
            .map(String::as_str)
            .take(3)
            .collect();
        assert_eq!(carbody, ["half_mass_kg", "half_ixx_kgm2", "half_iyy_kgm2"]);
        assert!(tree["schema_version"].is_integer());
        assert!(tree["longitudinal"]["free"].is_bool());
        assert_eq!(WagonParams::from_table(tree).unwrap(), p);
    }

    #[test]
    fn an_override_changes_exactly_that_field() {
        let p = WagonParams::default();
        // an integer for a float parameter is that float
        let q = p
            .with_overrides(table("[carbody]\nhalf_mass_kg = 30000"))
            .unwrap();
        let mut want = p.clone();
        want.carbody.half_mass_kg = 30_000.0;
        assert_eq!(q, want);
        let q = p
            .with_overrides(table(
                "[longitudinal]\nfree = false\n[primary]\nlenoir_angle_rad = 0.2",
            ))
            .unwrap();
        let mut want = p.clone();
        want.longitudinal.free = false;
        want.primary.lenoir_angle_rad = 0.2;
        assert_eq!(q, want);
        // the order of the tree survives the merge
        assert_eq!(q.to_table().unwrap().keys().nth(1).unwrap(), "carbody");
        assert_eq!(p.with_overrides(Table::new()).unwrap(), p);
    }

    #[test]
    fn unknown_names_are_named() {
        let p = WagonParams::default();
        let m = message(p.with_overrides(table("[no_such]\nx = 1.0")));
        assert_eq!(m, "unknown parameter section 'no_such'");
        let m = message(p.with_overrides(table("[bogie]\nno_such = 1.0")));
        assert_eq!(m, "unknown parameter bogie.no_such");
        // the schema version is not a section of the wagon
        let m = message(p.with_overrides(table("schema_version = 2")));
        assert_eq!(m, "unknown parameter section 'schema_version'");
        let m = message(WagonParams::from_table(table("[bogie]\nno_such = 1.0")));
        assert_eq!(m, "unknown parameter bogie.no_such");
    }

    #[test]
    fn wrong_types_name_the_parameter_and_the_type() {
        let p = WagonParams::default();
        let m = message(p.with_overrides(table("[carbody]\nhalf_mass_kg = true")));
        assert_eq!(m, "carbody.half_mass_kg must be a number, got boolean true");
        let m = message(p.with_overrides(table("[carbody]\nhalf_mass_kg = \"heavy\"")));
        assert_eq!(
            m,
            "carbody.half_mass_kg must be a number, got string \"heavy\""
        );
        let m = message(p.with_overrides(table("[longitudinal]\nfree = 1")));
        assert_eq!(
            m,
            "longitudinal.free must be a boolean (true or false), got integer 1"
        );
        let m = message(p.with_overrides(table("carbody = 3.0")));
        assert_eq!(
            m,
            "parameter section carbody must be a table of named values, got float 3"
        );
        let m = message(p.with_overrides(table("[carbody]\nhalf_mass_kg = [1.0]")));
        assert_eq!(m, "carbody.half_mass_kg must be a number, got array");
        let mut tree = p.to_table().unwrap();
        tree.insert("schema_version".into(), Value::Float(2.0));
        let m = message(WagonParams::from_table(tree));
        assert_eq!(m, "schema_version must be an integer, got float 2");
    }

    #[test]
    fn non_finite_and_negative_overrides_are_named() {
        let p = WagonParams::default();
        let m = message(p.with_overrides(table("[bogie]\nmass_kg = nan")));
        assert_eq!(m, "bogie.mass_kg = nan must be a finite number");
        let m = message(p.with_overrides(table("[bogie]\nmass_kg = -inf")));
        assert_eq!(m, "bogie.mass_kg = -inf must be a finite number");
        let m = message(p.with_overrides(table("[bogie]\nmass_kg = -1.0")));
        assert_eq!(m, "bogie.mass_kg must be finite and > 0, got -1");
        // the same check reads the parameter file
        let bad = DEFAULT_PARAMETER_FILE.replace("half_mass_kg = 40710.0", "half_mass_kg = inf");
        let m = message(WagonParams::from_toml_str(&bad, "x"));
        assert_eq!(m, "carbody.half_mass_kg = inf must be a finite number");
    }

    /// Walks every float field of the tree, so that a field added without a range check in
    /// `validate` (or listed there under another name) fails here.
    #[test]
    fn every_float_field_must_be_finite() {
        let tree = WagonParams::default().to_table().unwrap();
        let mut checked = 0;
        for (section, values) in &tree {
            let Some(values) = values.as_table() else {
                continue;
            };
            for (key, value) in values {
                if !value.is_float() {
                    continue;
                }
                let mut bad = tree.clone();
                bad[section.as_str()]
                    .as_table_mut()
                    .unwrap()
                    .insert(key.clone(), Value::Float(f64::NAN));
                let m = message(WagonParams::from_table(bad));
                assert_eq!(m, format!("{section}.{key} = nan must be a finite number"));
                checked += 1;
            }
        }
        // 75 float fields today; more may come, each covered by the walk
        assert!(checked >= 75, "{checked} float fields");
    }

    #[test]
    fn a_full_tree_needs_every_field() {
        let mut tree = WagonParams::default().to_table().unwrap();
        tree["bogie"].as_table_mut().unwrap().remove("mass_kg");
        let m = message(WagonParams::from_table(tree));
        assert!(m.contains("missing field `mass_kg`"), "{m}");
        // a field with a documented default may be left out, as in the file
        let mut tree = WagonParams::default().to_table().unwrap();
        tree["wheelset"]
            .as_table_mut()
            .unwrap()
            .remove("contact_virtual_penetration_factor");
        let p = WagonParams::from_table(tree).unwrap();
        assert_eq!(p.wheelset.contact_virtual_penetration_factor, 0.55);
    }
}
