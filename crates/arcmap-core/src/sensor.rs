//! Parameters of the simulated (or real) transducer pair.
//!
//! This is plain data, stored in every echo log; the physics that uses it
//! lives in `arcmap-sim`. Defaults are the thesis's values (section 2.3,
//! Appendix A and the MATLAB `pulser`); where the text and the code
//! disagree, the field's doc says which one is the default and why.

use serde::{Deserialize, Serialize};

/// The transducer pair and its echo-detection chain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SensorParams {
    /// Centre-to-centre separation of the two transducers, metres (9 cm).
    pub separation: f64,
    /// Half-beamwidth theta_0, radians (12.5 degrees, Polaroid 6500).
    pub half_beamwidth: f64,
    /// Resonance frequency f_0, hertz (49.4 kHz).
    pub frequency: f64,
    /// Speed of sound c, metres per second (343.3 m/s at 293 K).
    pub speed_of_sound: f64,
    /// Near-field limit r_min, metres (5.7 cm).
    pub r_min: f64,
    /// Aperture radius a, metres (2 cm).
    pub aperture_radius: f64,
    /// Angular step between the rays that model the beam, radians. The text
    /// says 0.5 degrees; the code's `0.01/pi*180` over a radian range is a
    /// slip. Default: 0.5 degrees.
    pub ray_step: f64,
    /// Sampling period of the received signal, seconds (1 us, `pulser`).
    pub sample_period: f64,
    /// Length of the recorded signal after each firing, seconds (47 ms,
    /// `pulser`; about 16 m of path, 8 m of monostatic range). Echoes whose
    /// time of flight is later are missed.
    pub record_length: f64,
    /// Standard deviation of the Gaussian envelope, seconds. The code's
    /// `exp(-(t-t_d)^2/tao)` with `tao = 2e-9` s^2 means sigma = 31.6 us; the
    /// text's 1 ms would make a pulse fifty cycles wide. Default: the code's.
    pub envelope_sigma: f64,
    /// Delay t_d from the start of the echo to the envelope peak, seconds.
    /// The code uses 110 us; the text 3/f_0 = 60.7 us. Default: the code's,
    /// which the thesis's maps were made with.
    pub envelope_delay: f64,
    /// Number of samples of the modelled pulse (220 in `pulser`).
    pub pulse_samples: u32,
    /// Peak amplitude A_max of an on-axis echo at r_min. `pulser` sets 35 and
    /// then reuses the variable as a loop index (a slip that makes the
    /// amplitude grow with the sample index); the intended constant is used.
    /// `pulser` also leaves out the angular factor; the simulator applies
    /// Appendix A's `exp(-theta^2 / (2 sigma_T^2))`, `sigma_T = theta_0 / 2`.
    pub amplitude: f64,
    /// Standard deviation of the additive white Gaussian noise (5e-3).
    pub noise_std: f64,
    /// Detection threshold of simple thresholding (2.75e-2, `pulser`'s,
    /// about 5.5 noise standard deviations; the text's Figure 2.1 example
    /// uses 0.025 = 5 sigma). With the default noise a noise-only sample
    /// crosses it with probability 1.9e-8, i.e. about one false alarm per
    /// thousand 47 ms records.
    pub threshold: f64,
    /// Time between two firings, seconds; only used to time-stamp echoes.
    pub firing_interval: f64,
    /// The geometric model under the echo-detection chain: which surfaces
    /// return an echo and along which path. Logs written before the field
    /// existed read as [`SensorModel::Exact`].
    pub model: SensorModel,
}

/// The geometric model of the simulated sensor. Both feed the same
/// amplitude, noise and thresholding chain (`pulser`); they differ in which
/// reflections exist.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SensorModel {
    /// Exact specular geometry against the world's segments: normal
    /// incidence (monostatic), equal angles (bistatic), right-angle corners
    /// as retro-reflectors, occlusion.
    #[default]
    Exact,
    /// The thesis's own raster model (`sonarPut5`, `sonarPut5_d`, `isPerp2`,
    /// `doesSee`): rays across the beam on a 1 cm raster of the world, each
    /// ray's first wall cell accepted when the wall extends on both sides
    /// perpendicular to the ray.
    Thesis(RasterSensor),
}

impl SensorModel {
    /// The model's name on the command line and in reports: `exact` or
    /// `thesis`.
    pub fn name(&self) -> &'static str {
        match self {
            SensorModel::Exact => "exact",
            SensorModel::Thesis(_) => "thesis",
        }
    }

    /// The model named `exact` or `thesis` (the latter with the thesis's
    /// constants), or `None` for any other name.
    pub fn by_name(name: &str) -> Option<SensorModel> {
        match name {
            "exact" => Some(SensorModel::Exact),
            "thesis" => Some(SensorModel::Thesis(RasterSensor::default())),
            _ => None,
        }
    }
}

/// The constants of the thesis's raster sensor model. Defaults are the
/// printed code's (`sonarPut5`, `isPerp2`, `doesSee`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RasterSensor {
    /// Edge of a raster cell, metres: the thesis's 1 cm pixel.
    pub cell_size: f64,
    /// Angle between two rays of the beam, radians. `sonarPut5` steps
    /// `0.01/pi*180` over a range in radians, which as printed would cast a
    /// single ray; 0.01 rad (44 rays over +-12.5 degrees) is the reading
    /// that gives the thesis's maps.
    pub ray_step: f64,
    /// `isPerp2`'s `tol`: a monostatic ray's first wall cell is accepted
    /// when the cells this many cells away on both sides, perpendicular to
    /// the ray, are wall too (10).
    pub perpendicular_tolerance: u32,
    /// `doesSee`'s `tol`: the same test for a crosstalk (ab, ba) path, on
    /// both sides perpendicular to the bisector of the two transducers'
    /// directions to the cell (7).
    pub crosstalk_tolerance: u32,
    /// Copy the printed code's sign slip: `isPerp2` and `doesSee` add the
    /// perpendicular offset to the image row with the wrong sign, which
    /// mirrors the test for oblique rays. Off by default: with it a port
    /// lands far from the thesis's tables.
    pub mirrored_rows: bool,
}

impl Default for RasterSensor {
    fn default() -> Self {
        RasterSensor {
            cell_size: 0.01,
            ray_step: 0.01,
            perpendicular_tolerance: 10,
            crosstalk_tolerance: 7,
            mirrored_rows: false,
        }
    }
}

impl SensorParams {
    /// The longest monostatic range the recording window holds, metres:
    /// `speed_of_sound * record_length / 2` (8.07 m by default). No echo
    /// lies further from its transducer.
    pub fn reach(&self) -> f64 {
        self.speed_of_sound * self.record_length / 2.0
    }
}

impl Default for SensorParams {
    fn default() -> Self {
        SensorParams {
            separation: 0.09,
            half_beamwidth: 12.5_f64.to_radians(),
            frequency: 49.4e3,
            speed_of_sound: 343.3,
            r_min: 0.057,
            aperture_radius: 0.02,
            ray_step: 0.5_f64.to_radians(),
            sample_period: 1e-6,
            record_length: 0.047,
            envelope_sigma: (2e-9_f64 / 2.0).sqrt(),
            envelope_delay: 1.1e-4,
            pulse_samples: 220,
            amplitude: 35.0,
            noise_std: 5e-3,
            threshold: 2.75e-2,
            firing_interval: 0.05,
            model: SensorModel::Exact,
        }
    }
}
