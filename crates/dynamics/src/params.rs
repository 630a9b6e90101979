//! Parameter sets: typed structs loaded from the TOML presets in `presets/`.
//!
//! A preset file has top-level `name`, `description` and `assumed`, and the tables
//! `[bike]` (with `kind = "lateral"` or `kind = "vertical"`), `[motor]`, `[design]` and an
//! optional `[dlqr]`. Unknown fields anywhere are rejected. [`Preset::from_toml_str`]
//! reads each table on its own, and `[bike]` in two steps (its `kind`, then the struct
//! of that kind, which has `deny_unknown_fields`), rather than through the derived
//! `Deserialize` of the internally tagged [`BikeParams`]: serde buffers an internally
//! tagged enum's content before choosing the variant, which loses the position and the
//! table of an error, and `deny_unknown_fields` on such an enum itself is not applied
//! to its variants. The tests check that an unknown field inside `[bike]` is rejected
//! both ways.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::DynamicsError;

/// Standard gravity used when a preset does not give one, m/s^2.
pub const GRAVITY_M_S2: f64 = 9.81;

/// The lateral-pendulum bicycle (the paper's eqs. 4-11).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LateralParams {
    /// Bicycle mass `M`, kg.
    pub bike_mass_kg: f64,
    /// Height of the bicycle's centre of mass above the ground `H`, m.
    pub bike_com_height_m: f64,
    /// Roll inertia of the bicycle about the rear-wheel ground line `I_r`, kg m^2.
    pub bike_roll_inertia_kg_m2: f64,
    /// Pendulum mass `m_n`, kg.
    pub pendulum_mass_kg: f64,
    /// Height of the pendulum hinge above the ground `h_n`, m.
    pub pendulum_hinge_height_m: f64,
    /// Distance of the pendulum's centre of mass from its hinge `L`, m.
    pub pendulum_length_m: f64,
    /// Pendulum inertia about its centre of mass, `I_xx`, kg m^2.
    pub pendulum_inertia_xx_kg_m2: f64,
    /// Pendulum inertia about its centre of mass, `I_yy`, kg m^2.
    pub pendulum_inertia_yy_kg_m2: f64,
    /// Pendulum inertia about its centre of mass, `I_zz` (hinge axis), kg m^2.
    pub pendulum_inertia_zz_kg_m2: f64,
    /// Gravity, m/s^2.
    pub gravity_m_s2: f64,
}

/// The two-link vertical-pendulum bicycle (the paper's eqs. 11-12).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerticalParams {
    /// Bicycle mass `m1`, kg.
    pub bike_mass_kg: f64,
    /// Height of the bicycle's centre of mass above the ground line `L_g1`, m.
    pub bike_com_height_m: f64,
    /// Roll inertia of the bicycle about its own centre of mass `I1`, kg m^2.
    pub bike_inertia_com_kg_m2: f64,
    /// Pendulum mass `m2`, kg.
    pub pendulum_mass_kg: f64,
    /// Height of the pendulum hinge above the ground line `L1`, m.
    pub pendulum_hinge_height_m: f64,
    /// Distance of the pendulum's centre of mass from its hinge `L_g2`, m.
    pub pendulum_length_m: f64,
    /// Pendulum inertia about its own centre of mass `I2`, kg m^2.
    pub pendulum_inertia_kg_m2: f64,
    /// Gravity, m/s^2.
    pub gravity_m_s2: f64,
}

/// The paper's DC motor: `U' = -(R/L) U + (k_t/L) V - (k_t^2/L) n'`, `U` the torque.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Armature resistance `R`, ohm.
    pub resistance_ohm: f64,
    /// Armature inductance `L`, H.
    pub inductance_h: f64,
    /// Torque constant `k_t`, N m/A (equal to the back-EMF constant, V s/rad).
    pub torque_constant_nm_per_a: f64,
    /// Supply voltage limit, V (the command saturates at +-this).
    pub voltage_limit_v: f64,
}

/// Which bicycle a preset describes, with its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BikeParams {
    /// A lateral-pendulum bicycle.
    Lateral(LateralParams),
    /// A vertical-pendulum bicycle.
    Vertical(VerticalParams),
}

/// The paper's pole-placement design study for a preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignParams {
    /// The closed-loop poles the paper's genetic algorithm found, 1/s.
    pub poles: Vec<f64>,
    /// Motor torque limit of the study, N m.
    pub torque_limit_nm: f64,
    /// Initial roll angle of the study, deg.
    pub initial_roll_deg: f64,
    /// Initial roll rate of the study, deg/s.
    pub initial_roll_rate_deg_s: f64,
    /// What the paper reports this design achieves, where it reports something.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reported: Option<ReportedFigures>,
}

/// Figures the paper reports a design reaches: the claims a reproduction compares its
/// own figures with (not inputs of any model or design). Each is absent where the paper
/// reports no such figure for the study.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportedFigures {
    /// Peak pendulum rate from the study's initial condition, deg/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_pendulum_rate_deg_s: Option<f64>,
    /// An initial roll rate the paper says the design does not recover from, deg/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failing_roll_rate_deg_s: Option<f64>,
    /// The largest initial roll the same bicycle balances by its handlebar, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub handlebar_max_roll_deg: Option<f64>,
    /// The roll's 2 % settling time is at most this, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settling_time_s: Option<f64>,
    /// The roll's overshoot is below this, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_overshoot_deg: Option<f64>,
}

/// The paper's digital LQR on the motor model (its implementation section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DlqrParams {
    /// Diagonal of the state weight `Q` (5 entries).
    pub q_diag: Vec<f64>,
    /// Input weight `R`.
    pub r: f64,
    /// Sampling period, s.
    pub dt_s: f64,
    /// Initial roll rate of the study, deg/s.
    pub initial_roll_rate_deg_s: f64,
    /// The discrete plant the paper prints for this study, where it prints one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub printed_plant: Option<PrintedPlant>,
    /// What the paper reports this controller achieves, where it reports something.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reported: Option<ReportedFigures>,
}

/// A discrete plant `x[k+1] = A x[k] + B u[k]` as the paper prints it (rounded to its
/// printed digits), state `[x_r, x_r', n, n', U]`, input the motor voltage, at the
/// study's `dt_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrintedPlant {
    /// `A`, row by row (5 rows of 5).
    pub a: Vec<Vec<f64>>,
    /// `B`, the single input's column (5 entries), 1/V in the state's units.
    pub b: Vec<f64>,
}

/// One parameter set of the paper, as read from `presets/NAME.toml`.
///
/// Build one with [`Preset::from_toml_str`], [`Preset::load`] or [`builtin_preset`]:
/// those validate every value. (The serde derives are there for writing presets out and
/// for other formats; deserializing directly skips the range checks.)
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Preset {
    /// The preset's name (the file stem), e.g. `small-bike-lateral`.
    pub name: String,
    /// One line saying which bicycle of the paper this is.
    pub description: String,
    /// The bicycle and its pendulum.
    pub bike: BikeParams,
    /// The DC motor, which a model includes or not.
    pub motor: MotorParams,
    /// The paper's pole-placement study on this bicycle.
    pub design: DesignParams,
    /// The paper's DLQR study, where the paper gives one for this bicycle.
    pub dlqr: Option<DlqrParams>,
    /// Names of the fields whose values the paper does not give (chosen by us).
    pub assumed: Vec<String>,
}

impl Preset {
    /// Parses and validates a preset from TOML text; `origin` names the file in errors.
    ///
    /// # Errors
    /// [`DynamicsError::Preset`] naming the file, the field and the bound.
    ///
    /// # Example
    /// ```
    /// # use standstill_dynamics::{Preset, DynamicsError};
    /// let text = include_str!("../../../presets/small-bike-lateral.toml");
    /// let preset = Preset::from_toml_str(text, "small-bike-lateral.toml")?;
    /// assert_eq!(preset.name, "small-bike-lateral");
    ///
    /// let bad = text.replace("pendulum_mass_kg = 6.6", "pendulum_mass_kg = -1.0");
    /// let err = Preset::from_toml_str(&bad, "bad.toml").unwrap_err();
    /// assert_eq!(err.to_string(), "bad.toml: field `bike.pendulum_mass_kg`: must be > 0, got -1");
    /// # Ok::<(), DynamicsError>(())
    /// ```
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, DynamicsError> {
        let err = |field: &str, reason: String| DynamicsError::Preset {
            origin: origin.to_owned(),
            field: field.to_owned(),
            reason,
        };
        let document: toml::Table = toml::from_str(text).map_err(|e| {
            err(
                "(document)",
                format!("not valid TOML: {}", one_line(e.message())),
            )
        })?;
        let mut raw = document.clone();
        let bike_value = raw
            .remove("bike")
            .ok_or_else(|| err("bike", "missing table".to_owned()))?;
        let bike = parse_bike(bike_value).map_err(|(field, reason)| err(&field, reason))?;
        let motor: MotorParams = take_table(&mut raw, "motor")
            .map_err(|(field, reason)| err(&field, reason))?
            .ok_or_else(|| err("motor", "missing table".to_owned()))?;
        let design: DesignParams = take_table(&mut raw, "design")
            .map_err(|(field, reason)| err(&field, reason))?
            .ok_or_else(|| err("design", "missing table".to_owned()))?;
        let dlqr: Option<DlqrParams> =
            take_table(&mut raw, "dlqr").map_err(|(field, reason)| err(&field, reason))?;
        let rest: RawPreset = toml::Value::Table(raw)
            .try_into()
            .map_err(|e: toml::de::Error| err("(top level)", one_line(e.message())))?;
        let preset = Preset {
            name: rest.name,
            description: rest.description,
            bike,
            motor,
            design,
            dlqr,
            assumed: rest.assumed,
        };
        preset
            .validate(&document)
            .map_err(|(field, reason)| err(&field, reason))?;
        Ok(preset)
    }

    /// Reads and validates a preset file.
    ///
    /// # Errors
    /// [`DynamicsError::Io`] or [`DynamicsError::Preset`].
    ///
    /// # Example
    /// ```
    /// # use standstill_dynamics::{Preset, DynamicsError};
    /// let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
    ///     .join("../../presets/large-bike-lateral.toml");
    /// let preset = Preset::load(&path)?;
    /// assert_eq!(preset.design.initial_roll_deg, 6.0);
    /// # Ok::<(), DynamicsError>(())
    /// ```
    pub fn load(path: &Path) -> Result<Self, DynamicsError> {
        let text = std::fs::read_to_string(path).map_err(|source| DynamicsError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Range checks of every value, and each `assumed` entry names a field of `document`.
    fn validate(&self, document: &toml::Table) -> Result<(), (String, String)> {
        if self.name.trim().is_empty() {
            return Err(("name".into(), "must not be empty".into()));
        }
        match &self.bike {
            BikeParams::Lateral(p) => p.check("bike")?,
            BikeParams::Vertical(p) => p.check("bike")?,
        }
        self.motor.check("motor")?;
        self.design.check("design")?;
        if let Some(dlqr) = &self.dlqr {
            dlqr.check("dlqr")?;
        }
        for (i, entry) in self.assumed.iter().enumerate() {
            if !names_a_value(document, entry) {
                return Err((
                    format!("assumed[{i}]"),
                    format!("`{entry}` does not name a field of this preset"),
                ));
            }
        }
        Ok(())
    }
}

/// The top-level values of a preset file (its tables are read one by one, so that an
/// error names the table).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPreset {
    name: String,
    description: String,
    assumed: Vec<String>,
}

/// Removes the table `key` from `document` and deserializes it (unknown fields rejected
/// by the target type); `None` when it is absent.
fn take_table<T: serde::de::DeserializeOwned>(
    document: &mut toml::Table,
    key: &str,
) -> Result<Option<T>, (String, String)> {
    match document.remove(key) {
        None => Ok(None),
        Some(value @ toml::Value::Table(_)) => value
            .try_into()
            .map(Some)
            .map_err(|e: toml::de::Error| (key.to_owned(), one_line(e.message()))),
        Some(_) => Err((key.to_owned(), "must be a table".to_owned())),
    }
}

/// The `[bike]` table: its `kind`, then the parameters of that kind (unknown fields rejected).
fn parse_bike(value: toml::Value) -> Result<BikeParams, (String, String)> {
    let toml::Value::Table(mut table) = value else {
        return Err(("bike".into(), "must be a table".into()));
    };
    let kind = match table.remove("kind") {
        Some(toml::Value::String(kind)) => kind,
        Some(_) => return Err(("bike.kind".into(), "must be a string".into())),
        None => {
            return Err((
                "bike.kind".into(),
                "missing; one of \"lateral\", \"vertical\"".into(),
            ));
        }
    };
    let reason = |e: toml::de::Error| ("bike".to_owned(), one_line(e.message()));
    match kind.as_str() {
        "lateral" => toml::Value::Table(table)
            .try_into()
            .map(BikeParams::Lateral)
            .map_err(reason),
        "vertical" => toml::Value::Table(table)
            .try_into()
            .map(BikeParams::Vertical)
            .map_err(reason),
        other => Err((
            "bike.kind".into(),
            format!("unknown kind `{other}`; one of \"lateral\", \"vertical\""),
        )),
    }
}

/// Whether the dotted `path` (`bike.gravity_m_s2`) names a value in `document`.
fn names_a_value(document: &toml::Table, path: &str) -> bool {
    let mut parts = path.split('.');
    let Some(first) = parts.next() else {
        return false;
    };
    let mut value = match document.get(first) {
        Some(v) => v,
        None => return false,
    };
    for part in parts {
        value = match value.as_table().and_then(|t| t.get(part)) {
            Some(v) => v,
            None => return false,
        };
    }
    // A table itself is not a value that could have been assumed.
    !value.is_table()
}

fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// `value` is finite and strictly positive.
fn positive(section: &str, name: &str, value: f64) -> Result<(), (String, String)> {
    let field = format!("{section}.{name}");
    if !value.is_finite() {
        return Err((field, format!("must be finite, got {value}")));
    }
    if value <= 0.0 {
        return Err((field, format!("must be > 0, got {value}")));
    }
    Ok(())
}

/// `value` is finite and not negative.
fn non_negative(section: &str, name: &str, value: f64) -> Result<(), (String, String)> {
    let field = format!("{section}.{name}");
    if !value.is_finite() {
        return Err((field, format!("must be finite, got {value}")));
    }
    if value < 0.0 {
        return Err((field, format!("must be >= 0, got {value}")));
    }
    Ok(())
}

/// `value` is finite.
fn finite(section: &str, name: &str, value: f64) -> Result<(), (String, String)> {
    if !value.is_finite() {
        return Err((
            format!("{section}.{name}"),
            format!("must be finite, got {value}"),
        ));
    }
    Ok(())
}

impl LateralParams {
    fn check(&self, s: &str) -> Result<(), (String, String)> {
        positive(s, "bike_mass_kg", self.bike_mass_kg)?;
        positive(s, "bike_com_height_m", self.bike_com_height_m)?;
        positive(s, "bike_roll_inertia_kg_m2", self.bike_roll_inertia_kg_m2)?;
        positive(s, "pendulum_mass_kg", self.pendulum_mass_kg)?;
        positive(s, "pendulum_hinge_height_m", self.pendulum_hinge_height_m)?;
        positive(s, "pendulum_length_m", self.pendulum_length_m)?;
        positive(
            s,
            "pendulum_inertia_xx_kg_m2",
            self.pendulum_inertia_xx_kg_m2,
        )?;
        positive(
            s,
            "pendulum_inertia_yy_kg_m2",
            self.pendulum_inertia_yy_kg_m2,
        )?;
        positive(
            s,
            "pendulum_inertia_zz_kg_m2",
            self.pendulum_inertia_zz_kg_m2,
        )?;
        positive(s, "gravity_m_s2", self.gravity_m_s2)
    }
}

impl VerticalParams {
    fn check(&self, s: &str) -> Result<(), (String, String)> {
        positive(s, "bike_mass_kg", self.bike_mass_kg)?;
        positive(s, "bike_com_height_m", self.bike_com_height_m)?;
        positive(s, "bike_inertia_com_kg_m2", self.bike_inertia_com_kg_m2)?;
        positive(s, "pendulum_mass_kg", self.pendulum_mass_kg)?;
        positive(s, "pendulum_hinge_height_m", self.pendulum_hinge_height_m)?;
        positive(s, "pendulum_length_m", self.pendulum_length_m)?;
        positive(s, "pendulum_inertia_kg_m2", self.pendulum_inertia_kg_m2)?;
        positive(s, "gravity_m_s2", self.gravity_m_s2)
    }
}

impl MotorParams {
    fn check(&self, s: &str) -> Result<(), (String, String)> {
        positive(s, "resistance_ohm", self.resistance_ohm)?;
        positive(s, "inductance_h", self.inductance_h)?;
        positive(s, "torque_constant_nm_per_a", self.torque_constant_nm_per_a)?;
        positive(s, "voltage_limit_v", self.voltage_limit_v)
    }
}

impl DesignParams {
    fn check(&self, s: &str) -> Result<(), (String, String)> {
        if self.poles.is_empty() {
            return Err((format!("{s}.poles"), "must not be empty".into()));
        }
        for (i, &pole) in self.poles.iter().enumerate() {
            finite(s, &format!("poles[{i}]"), pole)?;
        }
        positive(s, "torque_limit_nm", self.torque_limit_nm)?;
        finite(s, "initial_roll_deg", self.initial_roll_deg)?;
        finite(s, "initial_roll_rate_deg_s", self.initial_roll_rate_deg_s)?;
        if let Some(reported) = &self.reported {
            reported.check(&format!("{s}.reported"))?;
        }
        Ok(())
    }
}

impl ReportedFigures {
    fn check(&self, s: &str) -> Result<(), (String, String)> {
        for (name, value) in [
            ("peak_pendulum_rate_deg_s", self.peak_pendulum_rate_deg_s),
            ("failing_roll_rate_deg_s", self.failing_roll_rate_deg_s),
            ("handlebar_max_roll_deg", self.handlebar_max_roll_deg),
            ("settling_time_s", self.settling_time_s),
            ("max_overshoot_deg", self.max_overshoot_deg),
        ] {
            if let Some(v) = value {
                positive(s, name, v)?;
            }
        }
        Ok(())
    }
}

impl DlqrParams {
    fn check(&self, s: &str) -> Result<(), (String, String)> {
        if self.q_diag.len() != 5 {
            return Err((
                format!("{s}.q_diag"),
                format!(
                    "must have 5 entries (one per state of the motor model), got {}",
                    self.q_diag.len()
                ),
            ));
        }
        for (i, &q) in self.q_diag.iter().enumerate() {
            non_negative(s, &format!("q_diag[{i}]"), q)?;
        }
        positive(s, "r", self.r)?;
        positive(s, "dt_s", self.dt_s)?;
        finite(s, "initial_roll_rate_deg_s", self.initial_roll_rate_deg_s)?;
        if let Some(plant) = &self.printed_plant {
            plant.check(&format!("{s}.printed_plant"))?;
        }
        if let Some(reported) = &self.reported {
            reported.check(&format!("{s}.reported"))?;
        }
        Ok(())
    }
}

impl PrintedPlant {
    fn check(&self, s: &str) -> Result<(), (String, String)> {
        // The motor model has five states and one input; a plant of another shape
        // cannot be the one the DLQR study is run on.
        if self.a.len() != 5 || self.a.iter().any(|row| row.len() != 5) {
            return Err((format!("{s}.a"), "must be 5 rows of 5 entries".into()));
        }
        if self.b.len() != 5 {
            return Err((
                format!("{s}.b"),
                format!("must have 5 entries, got {}", self.b.len()),
            ));
        }
        for (i, row) in self.a.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                finite(s, &format!("a[{i}][{j}]"), v)?;
            }
        }
        for (i, &v) in self.b.iter().enumerate() {
            finite(s, &format!("b[{i}]"), v)?;
        }
        Ok(())
    }
}

/// The preset files compiled into the crate, by name.
const BUILTIN: [(&str, &str); 3] = [
    (
        "small-bike-lateral",
        include_str!("../../../presets/small-bike-lateral.toml"),
    ),
    (
        "small-bike-vertical",
        include_str!("../../../presets/small-bike-vertical.toml"),
    ),
    (
        "large-bike-lateral",
        include_str!("../../../presets/large-bike-lateral.toml"),
    ),
];

/// Names of the presets compiled into this crate.
///
/// # Example
/// ```
/// assert!(standstill_dynamics::preset_names().contains(&"small-bike-vertical"));
/// ```
pub fn preset_names() -> &'static [&'static str] {
    &[
        "small-bike-lateral",
        "small-bike-vertical",
        "large-bike-lateral",
    ]
}

/// One of the presets compiled into this crate, by name.
///
/// # Errors
/// [`DynamicsError::UnknownPreset`] listing the known names.
///
/// # Example
/// ```
/// # use standstill_dynamics::{builtin_preset, BikeParams, DynamicsError};
/// let preset = builtin_preset("small-bike-lateral")?;
/// let BikeParams::Lateral(bike) = preset.bike else { panic!("a lateral bike") };
/// assert_eq!(bike.pendulum_mass_kg, 6.6);
/// assert!(builtin_preset("tandem").is_err());
/// # Ok::<(), DynamicsError>(())
/// ```
pub fn builtin_preset(name: &str) -> Result<Preset, DynamicsError> {
    let (file, text) =
        BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| DynamicsError::UnknownPreset {
                name: name.to_owned(),
                known: preset_names().join(", "),
            })?;
    Preset::from_toml_str(text, &format!("presets/{file}.toml"))
}
