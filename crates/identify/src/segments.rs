//! The ride cut into short segments, each simulated from its own initial state.
//!
//! The bicycle is unstable: simulated from the logged voltages alone, the model drifts
//! away from the ride within a second or so whatever its parameters. So the fit is an
//! output error on segments a fraction of a second long, each with its own initial
//! state (five more unknowns a segment, solved inside, see `fit.rs`).

use standstill_dynamics::nalgebra::{Vector1, Vector5};
use standstill_dynamics::{LateralBike, WithMotor, rk4_step};

use crate::{Ride, params};

/// The residual given to a simulation that blew up, in noise units.
const BLOWN_UP: f64 = 1e6;

/// The four channels of a residual row, in order.
pub const CHANNELS: [&str; 4] = ["gyro_x", "accel_y", "encoder", "current"];

/// Something that happens at a time within a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    /// The voltage changes.
    Voltage(f64),
    /// The IMU samples for this row.
    Imu(usize),
    /// The encoder and current are read for this row.
    Encoder(usize),
}

/// A segment of a ride: its events in time order, the measured rows, an initial guess.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Which ride, for messages.
    pub ride: usize,
    /// The time of its initial state, s.
    pub t0: f64,
    /// The voltage at `t0`.
    u0: f64,
    events: Vec<(f64, Event)>,
    /// Measured `[gyro, accel_y, encoder, current]` per row.
    pub measured: Vec<[f64; 4]>,
    /// The IMU's height, m.
    imu_height_m: f64,
    /// A first guess of the initial state from the measurements.
    pub x0_guess: [f64; 5],
}

/// How segments are cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cutting {
    /// Segment length, s.
    pub segment_s: f64,
    /// Rows per second kept (the samples are decimated to about this rate).
    pub row_rate_hz: f64,
    /// Time skipped after the daemon starts balancing (the hand lets go), s.
    pub settle_s: f64,
}

/// Cuts the balancing spans of `ride` into segments.
pub fn cut(ride_index: usize, ride: &Ride, cutting: &Cutting, kt: f64, g: f64) -> Vec<Segment> {
    let mut out = Vec::new();
    let min_spacing = 1.0 / cutting.row_rate_hz;
    for (from, to) in ride.balancing_spans() {
        let mut start = from + cutting.settle_s;
        while start + cutting.segment_s <= to {
            let end = start + cutting.segment_s;
            let first = ride
                .samples
                .partition_point(|s| s.imu_t_s.min(s.t_s) < start);
            let mut rows = Vec::new();
            let mut last_t = f64::NEG_INFINITY;
            for s in ride.samples[first..]
                .iter()
                .take_while(|s| s.t_s.max(s.imu_t_s) < end)
            {
                if s.t_s - last_t >= min_spacing * 0.999 {
                    rows.push(*s);
                    last_t = s.t_s;
                }
            }
            if rows.len() >= 8 {
                out.push(segment(ride_index, ride, &rows, end, kt, g));
            }
            start = end;
        }
    }
    out
}

fn segment(
    ride_index: usize,
    ride: &Ride,
    rows: &[crate::RideSample],
    end: f64,
    kt: f64,
    g: f64,
) -> Segment {
    let t0 = rows[0].imu_t_s.min(rows[0].t_s);
    let mut events: Vec<(f64, Event)> = Vec::with_capacity(rows.len() * 2 + 64);
    for (i, r) in rows.iter().enumerate() {
        events.push((r.imu_t_s, Event::Imu(i)));
        events.push((r.t_s, Event::Encoder(i)));
    }
    let first_command = ride.commands.partition_point(|c| c.t_s <= t0);
    for c in ride.commands[first_command..]
        .iter()
        .take_while(|c| c.t_s < end)
    {
        events.push((c.t_s, Event::Voltage(c.voltage_v)));
    }
    // A stable sort: a voltage and a sample at the same instant keep their order, and
    // the outputs do not depend on it (the voltage moves the torque's rate only).
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    let measured = rows
        .iter()
        .map(|r| {
            [
                r.gyro_x_rad_s,
                r.accel_y_m_s2,
                r.pendulum_angle_rad,
                r.current_a,
            ]
        })
        .collect();
    // The first guess: roll from the lateral specific force (ignoring the roll
    // acceleration), rates from the gyro and the encoder's slope, torque from the
    // current.
    let (a, b) = (&rows[0], &rows[rows.len().min(4) - 1]);
    let dt = (b.t_s - a.t_s).max(1e-6);
    let x0_guess = [
        (a.accel_y_m_s2 / g).clamp(-1.0, 1.0).asin(),
        a.gyro_x_rad_s,
        a.pendulum_angle_rad,
        (b.pendulum_angle_rad - a.pendulum_angle_rad) / dt,
        a.current_a * kt,
    ];
    Segment {
        ride: ride_index,
        t0,
        u0: ride.voltage_at(t0),
        events,
        measured,
        imu_height_m: ride.imu_height_m,
        x0_guess,
    }
}

/// What a simulation needs besides the segment and its initial state.
#[derive(Debug, Clone, Copy)]
pub struct Simulator {
    /// The model.
    pub model: WithMotor<LateralBike>,
    /// The gyro's bias, rad/s.
    pub gyro_bias_rad_s: f64,
    /// The current sense's offset, A.
    pub current_offset_a: f64,
    /// The longest RK4 step, s.
    pub max_step_s: f64,
    /// Each channel's weight (one over its noise).
    pub weights: [f64; 4],
}

impl Simulator {
    /// A simulator at the fit's parameter vector.
    pub fn at(base: &params::Physical, theta: &[f64], max_step_s: f64, weights: [f64; 4]) -> Self {
        Self {
            model: base.at(theta).model(),
            gyro_bias_rad_s: theta[params::GYRO_BIAS],
            current_offset_a: theta[params::CURRENT_OFFSET],
            max_step_s,
            weights,
        }
    }

    /// The weighted residuals (model minus measurement, row by row, four a row) of
    /// `segment` simulated from `x0`, written into `out` (`4 * rows` long).
    pub fn residuals(&self, segment: &Segment, x0: &[f64; 5], out: &mut [f64]) {
        let model = &self.model;
        let g = model.bike.params.gravity_m_s2;
        let kt = model.motor.torque_constant_nm_per_a;
        let mut x = Vector5::from_column_slice(x0);
        let mut u = Vector1::new(segment.u0);
        let mut t = segment.t0;
        for &(at, event) in &segment.events {
            let span = at - t;
            if span > 0.0 {
                let steps = (span / self.max_step_s).ceil().max(1.0);
                let h = span / steps;
                for _ in 0..steps as usize {
                    x = rk4_step(model, &x, &u, h);
                }
                t = at;
            }
            match event {
                Event::Voltage(v) => u[0] = v,
                Event::Imu(row) => {
                    let acc = params::roll_acceleration(model, &x, u[0]);
                    let m = &segment.measured[row];
                    let w = &self.weights;
                    out[4 * row] = (x[1] + self.gyro_bias_rad_s - m[0]) * w[0];
                    out[4 * row + 1] = (g * x[0].sin() - segment.imu_height_m * acc - m[1]) * w[1];
                }
                Event::Encoder(row) => {
                    let m = &segment.measured[row];
                    let w = &self.weights;
                    out[4 * row + 2] = (x[2] - m[2]) * w[2];
                    out[4 * row + 3] = (x[4] / kt + self.current_offset_a - m[3]) * w[3];
                }
            }
        }
        // A model that blew up (a trial step far off) gets large, finite residuals, so
        // that the optimizer takes a shorter step rather than stopping.
        for r in out.iter_mut() {
            *r = if r.is_finite() {
                r.clamp(-BLOWN_UP, BLOWN_UP)
            } else {
                BLOWN_UP
            };
        }
    }
}
