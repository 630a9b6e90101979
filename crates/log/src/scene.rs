//! The bicycle as Foxglove draws it: a [`SceneUpdate`] per instant on [`CHANNEL_SCENE`]
//! and each event as a [`Log`] line on [`CHANNEL_LOG`].
//!
//! The scene is one entity, `bicycle`, in the fixed frame [`SCENE_FRAME`] (x forward
//! along the ground contact line, y to the left, z up: the convention of Foxglove's 3D
//! panel). Roll is a rotation about the x axis by the right-hand rule, so a positive
//! roll tips the frame's top towards -y. Every primitive carries its own pose in that
//! frame: an update is self-contained, so a player that seeks into the middle of a log
//! draws the right picture from the one message it lands on, without transforms.
//!
//! The pendulum is placed exactly where the models of `standstill-dynamics` have it
//! (the unit tests check it against their potential energy and mass matrix):
//!
//! - **lateral** (`crates/dynamics/src/lateral.rs`): the hinge at height `h_n` on the
//!   frame, the pendulum swinging in the frame's own plane (the plane that is horizontal
//!   when the bicycle is upright), its centre of mass at `L (-cos n, sin n, 0)` from the
//!   hinge in the frame's axes, so that it rises by `L sin n sin roll`;
//! - **vertical** (`crates/dynamics/src/vertical.rs`): the hinge at height `L1`, the
//!   pendulum in the roll plane at `theta2` from the frame's own up axis, leaning the
//!   same way as a positive roll.
//!
//! Drawn-only sizes (wheels, wheelbase, the frame's height) do not enter the models;
//! they have defaults so that a caller needs only the four model quantities.

use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, LinePrimitive, Log, Point3, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3, line_primitive, log,
};
use serde::{Deserialize, Serialize};

/// Channel of the bicycle's 3D scene (`foxglove.SceneUpdate`, protobuf).
pub const CHANNEL_SCENE: &str = "/scene";
/// Channel of the events as Foxglove log lines (`foxglove.Log`, protobuf).
pub const CHANNEL_LOG: &str = "/log";
/// The frame every scene entity is drawn in.
pub const SCENE_FRAME: &str = "world";
/// The id of the scene's one entity (each update replaces the last).
pub const SCENE_ENTITY_ID: &str = "bicycle";
/// The `name` of every [`Log`] line [`event_log`] makes.
pub const LOG_NAME: &str = "standstilld";

/// Which pendulum the bicycle carries, and so how the pendulum angle places it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PendulumKind {
    /// A pendulum swinging in the frame's own plane (the paper's lateral pendulum).
    Lateral,
    /// A pendulum swinging in the roll plane (the paper's two-link model).
    Vertical,
}

/// What the drawing needs of the bicycle, metres.
///
/// The first four fields are the model's (a preset's `bike_com_height_m`,
/// `pendulum_hinge_height_m`, `pendulum_length_m`); the rest only size the picture.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SceneGeometry {
    /// Which pendulum.
    pub pendulum: PendulumKind,
    /// Height of the bicycle's centre of mass above the ground line, m.
    pub com_height_m: f64,
    /// Height of the pendulum's hinge above the ground line, on the frame, m.
    pub pendulum_hinge_height_m: f64,
    /// Distance of the pendulum's centre of mass (the drawn bob) from its hinge, m.
    pub pendulum_length_m: f64,
    /// Drawn only: the wheels' radius, m.
    #[serde(default = "default_wheel_radius_m")]
    pub wheel_radius_m: f64,
    /// Drawn only: the distance between the wheel centres, m.
    #[serde(default = "default_wheelbase_m")]
    pub wheelbase_m: f64,
    /// Drawn only: the frame's height above the ground line; `None` draws it a quarter
    /// above the higher of the centre of mass and the hinge.
    #[serde(default)]
    pub frame_height_m: Option<f64>,
    /// Drawn only: the bob's diameter, m.
    #[serde(default = "default_bob_diameter_m")]
    pub bob_diameter_m: f64,
}

fn default_wheel_radius_m() -> f64 {
    0.1
}
fn default_wheelbase_m() -> f64 {
    0.5
}
fn default_bob_diameter_m() -> f64 {
    0.05
}

impl SceneGeometry {
    /// A geometry with the model's quantities and the default drawn sizes.
    pub fn new(
        pendulum: PendulumKind,
        com_height_m: f64,
        pendulum_hinge_height_m: f64,
        pendulum_length_m: f64,
    ) -> Self {
        Self {
            pendulum,
            com_height_m,
            pendulum_hinge_height_m,
            pendulum_length_m,
            wheel_radius_m: default_wheel_radius_m(),
            wheelbase_m: default_wheelbase_m(),
            frame_height_m: None,
            bob_diameter_m: default_bob_diameter_m(),
        }
    }

    /// The drawn frame's height: [`frame_height_m`](Self::frame_height_m) or its default.
    pub fn frame_height(&self) -> f64 {
        self.frame_height_m
            .unwrap_or(1.25 * self.com_height_m.max(self.pendulum_hinge_height_m))
    }

    /// Where the frame's top (the middle of its upper edge) is, in [`SCENE_FRAME`], m.
    pub fn frame_top(&self, roll_rad: f64) -> [f64; 3] {
        rolled(roll_rad, [0.0, 0.0, self.frame_height()])
    }

    /// Where the pendulum's hinge is, in [`SCENE_FRAME`], m.
    pub fn pendulum_hinge(&self, roll_rad: f64) -> [f64; 3] {
        rolled(roll_rad, [0.0, 0.0, self.pendulum_hinge_height_m])
    }

    /// Where the pendulum's centre of mass (the drawn bob) is, in [`SCENE_FRAME`], m.
    pub fn pendulum_bob(&self, roll_rad: f64, pendulum_angle_rad: f64) -> [f64; 3] {
        let (s, c) = pendulum_angle_rad.sin_cos();
        let (h, l) = (self.pendulum_hinge_height_m, self.pendulum_length_m);
        let in_frame = match self.pendulum {
            // In the frame's plane: its lateral offset L sin n is what tilts with the
            // roll (the model's PE term m_n g L sin n sin roll); the along-track part
            // L cos n never enters the model, and is drawn trailing the hinge.
            PendulumKind::Lateral => [-l * c, l * s, h],
            // In the roll plane, at theta2 from the frame's up axis, leaning the way a
            // positive roll leans (-y).
            PendulumKind::Vertical => [0.0, -l * s, h + l * c],
        };
        rolled(roll_rad, in_frame)
    }
}

/// A point given in the frame's own axes, in [`SCENE_FRAME`] after the roll about x.
fn rolled(roll_rad: f64, [x, y, z]: [f64; 3]) -> [f64; 3] {
    let (s, c) = roll_rad.sin_cos();
    [x, c * y - s * z, s * y + c * z]
}

/// The rotation about x by `angle_rad`.
fn about_x(angle_rad: f64) -> Quaternion {
    let (s, c) = (0.5 * angle_rad).sin_cos();
    Quaternion {
        x: s,
        y: 0.0,
        z: 0.0,
        w: c,
    }
}

fn vector([x, y, z]: [f64; 3]) -> Vector3 {
    Vector3 { x, y, z }
}

fn pose(position: [f64; 3], orientation: Quaternion) -> Option<Pose> {
    Some(Pose {
        position: Some(vector(position)),
        orientation: Some(orientation),
    })
}

fn color(r: f64, g: f64, b: f64) -> Option<Color> {
    Some(Color { r, g, b, a: 1.0 })
}

/// A nanosecond time as a Foxglove timestamp (saturating past the year 2106).
pub fn timestamp(ns: u64) -> Timestamp {
    u32::try_from(ns / 1_000_000_000).map_or(Timestamp::MAX, |sec| {
        // The remainder is below 1e9, so `new` does not carry (and cannot panic).
        Timestamp::new(sec, (ns % 1_000_000_000) as u32)
    })
}

/// The bicycle at one instant: the frame rolled by `roll_rad` about its ground contact
/// line, the pendulum at `pendulum_angle_rad` on it, stamped `timestamp_ns` (the time
/// Foxglove shows: the writer passes the message's log time).
///
/// One entity [`SCENE_ENTITY_ID`] in [`SCENE_FRAME`] with, in this order: cubes
/// `[frame]`, cylinders `[rear wheel, front wheel]`, spheres `[centre of mass, bob]`,
/// lines `[pendulum rod from hinge to bob]`. The frame cube's orientation is the roll
/// about x; its top edge is at [`SceneGeometry::frame_top`].
pub fn bicycle_scene(
    geometry: &SceneGeometry,
    roll_rad: f64,
    pendulum_angle_rad: f64,
    timestamp_ns: u64,
) -> SceneUpdate {
    let mut update = SceneUpdate {
        deletions: Vec::new(),
        entities: vec![skeleton(geometry)],
    };
    set_bicycle_pose(
        &mut update,
        geometry,
        roll_rad,
        pendulum_angle_rad,
        timestamp_ns,
    );
    update
}

/// Moves a scene made by [`bicycle_scene`] with the same `geometry` to another
/// instant, in place: it only overwrites numbers, so it allocates nothing (the log
/// writer calls it every scene tick). A `update` of another shape is rebuilt first.
pub fn set_bicycle_pose(
    update: &mut SceneUpdate,
    geometry: &SceneGeometry,
    roll_rad: f64,
    pendulum_angle_rad: f64,
    timestamp_ns: u64,
) {
    let shaped = update.entities.len() == 1 && {
        let e = &update.entities[0];
        e.cubes.len() == 1
            && e.cylinders.len() == 2
            && e.spheres.len() == 2
            && e.lines.len() == 1
            && e.lines[0].points.len() == 2
    };
    if !shaped {
        update.deletions.clear();
        update.entities.clear();
        update.entities.push(skeleton(geometry));
    }
    let entity = &mut update.entities[0];
    let roll = about_x(roll_rad);
    let r = geometry.wheel_radius_m;
    let half_base = 0.5 * geometry.wheelbase_m;
    // A cylinder's axis is its z; the wheels' axles are along the frame's y, a quarter
    // turn about x on top of the roll (both about x: the angles add).
    let wheel_orientation = about_x(roll_rad + std::f64::consts::FRAC_PI_2);
    let hinge = geometry.pendulum_hinge(roll_rad);
    let bob = geometry.pendulum_bob(roll_rad, pendulum_angle_rad);

    entity.timestamp = Some(timestamp(timestamp_ns));
    entity.cubes[0].pose = pose(
        rolled(roll_rad, [0.0, 0.0, 0.5 * geometry.frame_height()]),
        roll,
    );
    entity.cylinders[0].pose = pose(rolled(roll_rad, [-half_base, 0.0, r]), wheel_orientation);
    entity.cylinders[1].pose = pose(rolled(roll_rad, [half_base, 0.0, r]), wheel_orientation);
    entity.spheres[0].pose = pose(rolled(roll_rad, [0.0, 0.0, geometry.com_height_m]), roll);
    entity.spheres[1].pose = pose(bob, roll);
    for (point, [x, y, z]) in entity.lines[0].points.iter_mut().zip([hinge, bob]) {
        *point = Point3 { x, y, z };
    }
}

/// The scene's entity with its sizes and colours and every pose at the origin.
fn skeleton(geometry: &SceneGeometry) -> SceneEntity {
    let r = geometry.wheel_radius_m;
    let d = geometry.bob_diameter_m;
    let wheel = CylinderPrimitive {
        pose: None,
        size: Some(vector([2.0 * r, 2.0 * r, 0.2 * r])),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: color(0.15, 0.15, 0.15),
    };
    let orange = color(0.9, 0.3, 0.1);
    SceneEntity {
        timestamp: None,
        frame_id: SCENE_FRAME.to_string(),
        id: SCENE_ENTITY_ID.to_string(),
        // No lifetime: it stays until the next update replaces it.
        lifetime: None,
        frame_locked: false,
        cubes: vec![CubePrimitive {
            pose: None,
            size: Some(vector([
                geometry.wheelbase_m,
                0.02,
                geometry.frame_height(),
            ])),
            color: color(0.2, 0.45, 0.8),
        }],
        cylinders: vec![wheel; 2],
        spheres: vec![
            SpherePrimitive {
                pose: None,
                size: Some(vector([0.6 * d, 0.6 * d, 0.6 * d])),
                color: color(0.95, 0.95, 0.2),
            },
            SpherePrimitive {
                pose: None,
                size: Some(vector([d, d, d])),
                color: orange,
            },
        ],
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            // The points are in the scene frame already.
            pose: pose([0.0; 3], about_x(0.0)),
            thickness: 0.01,
            scale_invariant: false,
            points: vec![Point3::default(); 2],
            color: orange,
            colors: Vec::new(),
            indices: Vec::new(),
        }],
        ..SceneEntity::default()
    }
}

/// How much an event matters, for a viewer (Foxglove's log level).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EventLevel {
    /// What happened in the normal course (start-up, arming, shutdown).
    #[default]
    Info,
    /// The controller stopped the motor, or refused a request.
    Warning,
    /// A fault.
    Error,
}

impl EventLevel {
    /// Foxglove's level.
    fn foxglove(self) -> log::Level {
        match self {
            Self::Info => log::Level::Info,
            Self::Warning => log::Level::Warning,
            Self::Error => log::Level::Error,
        }
    }
}

/// An event as a Foxglove log line at `level`: the message is `kind: detail` with the
/// detail as compact JSON, the name [`LOG_NAME`], stamped `timestamp_ns` (the time
/// Foxglove shows).
pub fn event_log(
    timestamp_ns: u64,
    kind: &str,
    level: EventLevel,
    detail: &serde_json::Value,
) -> Log {
    Log {
        timestamp: Some(timestamp(timestamp_ns)),
        level: level.foxglove() as i32,
        message: format!("{kind}: {detail}"),
        name: LOG_NAME.to_string(),
        file: String::new(),
        line: 0,
    }
}

#[cfg(test)]
mod tests {
    use standstill_dynamics::nalgebra::Vector4;
    use standstill_dynamics::{BikeParams, LateralBike, Model, VerticalBike, builtin_preset};

    use super::*;

    /// (roll, pendulum angle) pairs, rad: upright, each alone, both, large.
    const PAIRS: [(f64, f64); 6] = [
        (0.0, 0.0),
        (0.1, 0.0),
        (0.0, 0.7),
        (-0.2, 0.4),
        (0.35, -1.2),
        (-1.0, 2.5),
    ];

    fn lateral() -> (LateralBike, SceneGeometry) {
        let BikeParams::Lateral(p) = builtin_preset("small-bike-lateral").expect("preset").bike
        else {
            unreachable!("the preset is lateral")
        };
        let geometry = SceneGeometry::new(
            PendulumKind::Lateral,
            p.bike_com_height_m,
            p.pendulum_hinge_height_m,
            p.pendulum_length_m,
        );
        (LateralBike::new(p), geometry)
    }

    fn vertical() -> (VerticalBike, SceneGeometry) {
        let BikeParams::Vertical(p) = builtin_preset("small-bike-vertical").expect("preset").bike
        else {
            unreachable!("the preset is vertical")
        };
        let geometry = SceneGeometry::new(
            PendulumKind::Vertical,
            p.bike_com_height_m,
            p.pendulum_hinge_height_m,
            p.pendulum_length_m,
        );
        (VerticalBike::new(p), geometry)
    }

    /// d(bob)/d(roll) . d(bob)/d(angle) by central differences.
    fn coupling(geometry: &SceneGeometry, roll: f64, angle: f64) -> (f64, f64) {
        let h = 1e-6;
        let diff = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|i| (a[i] - b[i]) / (2.0 * h));
        let d_roll = diff(
            geometry.pendulum_bob(roll + h, angle),
            geometry.pendulum_bob(roll - h, angle),
        );
        let d_angle = diff(
            geometry.pendulum_bob(roll, angle + h),
            geometry.pendulum_bob(roll, angle - h),
        );
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        (dot(d_roll, d_angle), dot(d_angle, d_angle))
    }

    fn drawn_bob(update: &SceneUpdate) -> [f64; 3] {
        let p = update.entities[0].spheres[1]
            .pose
            .expect("set")
            .position
            .expect("set");
        [p.x, p.y, p.z]
    }

    #[test]
    fn lateral_bob_is_where_the_model_has_it() {
        let (bike, geometry) = lateral();
        let p = bike.params;
        for (roll, angle) in PAIRS {
            let update = bicycle_scene(&geometry, roll, angle, 0);
            let bob = drawn_bob(&update);
            assert_eq!(bob, geometry.pendulum_bob(roll, angle));
            // Height: the model's potential energy at rest, less the frame's own term.
            let potential = bike.energy(&Vector4::new(roll, 0.0, angle, 0.0));
            let frame = p.gravity_m_s2 * p.bike_mass_kg * p.bike_com_height_m * roll.cos();
            let height = (potential - frame) / (p.pendulum_mass_kg * p.gravity_m_s2);
            assert!(
                (bob[2] - height).abs() < 1e-12,
                "{roll} {angle}: {bob:?} {height}"
            );
            // Horizontal placement: the kinetic energy's coupling M12 = m_n dp/droll .
            // dp/dn and M22 - Izz = m_n |dp/dn|^2 fix the swing in the frame's plane.
            let m = bike.mass_matrix(&Vector4::new(roll, 0.0, angle, 0.0));
            let (cross, swing) = coupling(&geometry, roll, angle);
            assert!((m[(0, 1)] / p.pendulum_mass_kg - cross).abs() < 1e-8);
            let izz = (m[(1, 1)] - p.pendulum_inertia_zz_kg_m2) / p.pendulum_mass_kg;
            assert!((izz - swing).abs() < 1e-8);
            // The hinge is on the frame at h_n.
            let hinge = geometry.pendulum_hinge(roll);
            let distance = (0..3).map(|i| (bob[i] - hinge[i]).powi(2)).sum::<f64>();
            assert!((distance.sqrt() - p.pendulum_length_m).abs() < 1e-12);
        }
        // In the frame's plane: upright, the bob is at the hinge's height whatever n.
        assert!((geometry.pendulum_bob(0.0, 1.0)[2] - p.pendulum_hinge_height_m).abs() < 1e-15);
    }

    #[test]
    fn vertical_bob_is_where_the_model_has_it() {
        let (bike, geometry) = vertical();
        let p = bike.params;
        for (roll, angle) in PAIRS {
            let bob = drawn_bob(&bicycle_scene(&geometry, roll, angle, 0));
            let potential = bike.energy(&Vector4::new(roll, 0.0, angle, 0.0));
            let frame = p.gravity_m_s2 * p.bike_mass_kg * p.bike_com_height_m * roll.cos();
            let height = (potential - frame) / (p.pendulum_mass_kg * p.gravity_m_s2);
            assert!(
                (bob[2] - height).abs() < 1e-12,
                "{roll} {angle}: {bob:?} {height}"
            );
            // The model's (derived) coupling g + b cos th2 = I2 + m2 dp/dth1 . dp/dth2.
            let m = bike.mass_matrix(&Vector4::new(roll, 0.0, angle, 0.0));
            let (cross, swing) = coupling(&geometry, roll, angle);
            let expected = (m[(0, 1)] - p.pendulum_inertia_kg_m2) / p.pendulum_mass_kg;
            assert!((expected - cross).abs() < 1e-8, "{expected} {cross}");
            let j = (m[(1, 1)] - p.pendulum_inertia_kg_m2) / p.pendulum_mass_kg;
            assert!((j - swing).abs() < 1e-8);
            // In the roll plane, at the model's absolute angle th1 + th2 from vertical.
            assert_eq!(bob[0], 0.0);
            let hinge = geometry.pendulum_hinge(roll);
            let lean = (-(bob[1] - hinge[1])).atan2(bob[2] - hinge[2]);
            let absolute = (roll + angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            assert!((lean - absolute).abs() < 1e-12, "{lean} {absolute}");
        }
    }

    #[test]
    fn the_frame_follows_the_roll() {
        let (_, geometry) = lateral();
        let height = geometry.frame_height();
        for (roll, angle) in PAIRS {
            let update = bicycle_scene(&geometry, roll, angle, 0);
            let top = geometry.frame_top(roll);
            assert!((top[1] + height * roll.sin()).abs() < 1e-15);
            assert!((top[2] - height * roll.cos()).abs() < 1e-15);
            let frame = update.entities[0].cubes[0].pose.expect("set");
            let q = frame.orientation.expect("set");
            assert!(
                (q.x - (0.5 * roll).sin()).abs() < 1e-15
                    && (q.w - (0.5 * roll).cos()).abs() < 1e-15
            );
            assert_eq!((q.y, q.z), (0.0, 0.0));
            // The cube's centre is half way up the rolled frame, so its top edge is `top`.
            let c = frame.position.expect("set");
            assert!((2.0 * c.y - top[1]).abs() < 1e-15 && (2.0 * c.z - top[2]).abs() < 1e-15);
            // The wheels stay on the ground line's rolled axle: their centres at r.
            let wheel = update.entities[0].cylinders[0]
                .pose
                .expect("set")
                .position
                .expect("set");
            assert!((wheel.z - geometry.wheel_radius_m * roll.cos()).abs() < 1e-15);
        }
    }

    #[test]
    fn one_entity_stamped_and_replacing_the_last() {
        let (_, geometry) = vertical();
        let update = bicycle_scene(&geometry, 0.1, 0.2, 1_700_000_000_123_456_789);
        assert_eq!(update.entities.len(), 1);
        let entity = &update.entities[0];
        assert_eq!(entity.id, SCENE_ENTITY_ID);
        assert_eq!(entity.frame_id, SCENE_FRAME);
        let t = entity.timestamp.expect("set");
        assert_eq!((t.sec(), t.nsec()), (1_700_000_000, 123_456_789));
        assert_eq!(timestamp(u64::MAX), Timestamp::MAX);
    }

    #[test]
    fn moving_in_place_equals_building_afresh() {
        let (_, geometry) = lateral();
        let mut update = bicycle_scene(&geometry, 0.0, 0.0, 0);
        for (i, (roll, angle)) in PAIRS.into_iter().enumerate() {
            set_bicycle_pose(&mut update, &geometry, roll, angle, i as u64);
            assert_eq!(update, bicycle_scene(&geometry, roll, angle, i as u64));
        }
        let mut empty = SceneUpdate::default();
        set_bicycle_pose(&mut empty, &geometry, 0.3, 0.2, 9);
        assert_eq!(empty, bicycle_scene(&geometry, 0.3, 0.2, 9));
    }

    #[test]
    fn an_event_line_carries_its_level() {
        let detail = serde_json::json!({"code": 3});
        let line = event_log(5_000_000_001, "fault", EventLevel::Error, &detail);
        assert_eq!(line.level, log::Level::Error as i32);
        assert_eq!(line.message, r#"fault: {"code":3}"#);
        assert_eq!(line.name, LOG_NAME);
        assert_eq!(line.timestamp.expect("set").total_nanos(), 5_000_000_001);
        for (level, foxglove) in [
            (EventLevel::Info, log::Level::Info),
            (EventLevel::Warning, log::Level::Warning),
            (EventLevel::Error, log::Level::Error),
        ] {
            assert_eq!(event_log(0, "x", level, &detail).level, foxglove as i32);
        }
    }
}
