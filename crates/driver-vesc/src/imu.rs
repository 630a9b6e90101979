//! The IMU through Linux's Industrial I/O subsystem: an IIO device directory
//! (`/sys/bus/iio/devices/iio:deviceN`) with `in_anglvel_{x,y,z}_raw` and
//! `in_accel_{x,y,z}_raw` and their scales (`in_anglvel_scale`, rad/s per count;
//! `in_accel_scale`, m/s^2 per count, as the IIO ABI defines them). Most IMUs a bike
//! computer carries (BMI160, MPU-6050, LSM6DS3, ...) have a kernel driver that gives
//! these files.

use std::path::{Path, PathBuf};

use crate::VescError;

/// An IIO IMU, its scales read once.
#[derive(Debug, Clone)]
pub struct IioImu {
    dir: PathBuf,
    gyro_scale: f64,
    accel_scale: f64,
    /// Each body axis's sign (+1 or -1), for an IMU mounted with an axis reversed.
    axis_signs: [f64; 3],
}

/// One reading, in the body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    /// Angular rate, rad/s.
    pub gyro_rad_s: [f64; 3],
    /// Specific force, m/s^2.
    pub accel_m_s2: [f64; 3],
}

fn read_number(dir: &Path, name: &str) -> Result<f64, VescError> {
    let path = dir.join(name);
    let text = std::fs::read_to_string(&path).map_err(|e| VescError::Imu {
        path: path.clone(),
        problem: format!("cannot read it: {e}"),
    })?;
    let value: f64 = text.trim().parse().map_err(|_| VescError::Imu {
        path: path.clone(),
        problem: format!("`{}` is not a number", text.trim()),
    })?;
    if !value.is_finite() {
        return Err(VescError::Imu {
            path,
            problem: "not finite".into(),
        });
    }
    Ok(value)
}

impl IioImu {
    /// The IMU in `dir`, with its scales.
    ///
    /// # Errors
    /// [`VescError::Imu`] naming the file that is missing or not a number.
    pub fn open(dir: &Path, axis_signs: [f64; 3]) -> Result<Self, VescError> {
        Ok(Self {
            dir: dir.to_path_buf(),
            gyro_scale: read_number(dir, "in_anglvel_scale")?,
            accel_scale: read_number(dir, "in_accel_scale")?,
            axis_signs,
        })
    }

    /// The six channels now.
    ///
    /// # Errors
    /// [`VescError::Imu`] naming the channel that could not be read.
    pub fn read(&self) -> Result<ImuReading, VescError> {
        let mut reading = ImuReading {
            gyro_rad_s: [0.0; 3],
            accel_m_s2: [0.0; 3],
        };
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let sign = self.axis_signs[i];
            reading.gyro_rad_s[i] =
                sign * self.gyro_scale * read_number(&self.dir, &format!("in_anglvel_{axis}_raw"))?;
            reading.accel_m_s2[i] =
                sign * self.accel_scale * read_number(&self.dir, &format!("in_accel_{axis}_raw"))?;
        }
        Ok(reading)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_scaled_and_signed_per_axis() {
        let dir = std::env::temp_dir().join(format!("standstill-iio-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let write = |name: &str, value: &str| std::fs::write(dir.join(name), value).expect("write");
        write("in_anglvel_scale", "0.001064724\n");
        write("in_accel_scale", "0.000598550\n");
        for (axis, gyro, accel) in [("x", "10", "-5"), ("y", "-20", "0"), ("z", "0", "16384")] {
            write(&format!("in_anglvel_{axis}_raw"), gyro);
            write(&format!("in_accel_{axis}_raw"), accel);
        }
        let imu = IioImu::open(&dir, [1.0, -1.0, 1.0]).expect("opens");
        let r = imu.read().expect("reads");
        assert!((r.gyro_rad_s[0] - 0.010_647_24).abs() < 1e-12);
        assert!((r.gyro_rad_s[1] - 0.021_294_48).abs() < 1e-12, "y reversed");
        assert!((r.accel_m_s2[2] - 9.806_643_2).abs() < 1e-9);
        write("in_accel_y_raw", "x");
        let error = imu.read().expect_err("not a number");
        assert!(error.to_string().contains("in_accel_y_raw"), "{error}");
        let _ = std::fs::remove_dir_all(dir);
    }
}
