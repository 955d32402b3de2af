//! The echo model: one registered time of flight of one firing of a
//! transducer pair, with the geometry needed to draw its arc.

use crate::geometry::Point2;
use serde::{Deserialize, Serialize};

/// Which transducer of the pair transmitted and which received.
///
/// The thesis (section 2.3, Appendix A) fires transducer *a* then *b*; both
/// listen each time, so one pair position gives up to four echoes. `Aa` and
/// `Bb` are monostatic (circular arcs), `Ab` and `Ba` bistatic crosstalk
/// (elliptical arcs with the two transducers as foci).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Firing {
    /// a transmits, a receives.
    Aa,
    /// a transmits, b receives.
    Ab,
    /// b transmits, a receives.
    Ba,
    /// b transmits, b receives.
    Bb,
}

impl Firing {
    /// The four firings in the order the thesis fires them.
    pub const ALL: [Firing; 4] = [Firing::Aa, Firing::Ab, Firing::Ba, Firing::Bb];

    /// Whether the same transducer transmitted and received.
    pub fn is_monostatic(self) -> bool {
        matches!(self, Firing::Aa | Firing::Bb)
    }

    /// The lowercase two-letter name (`"aa"`, `"ab"`, `"ba"`, `"bb"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Firing::Aa => "aa",
            Firing::Ab => "ab",
            Firing::Ba => "ba",
            Firing::Bb => "bb",
        }
    }

    /// Index 0..4 in [`Firing::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for Firing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A pose of the transducer pair at which the four firings were made.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairPose {
    /// Index of this pose in its scenario (0-based, in measurement order).
    pub id: u32,
    /// Centre of the pair, metres.
    pub position: Point2,
    /// Line of sight of both transducers, radians counter-clockwise from +x.
    pub bearing: f64,
    /// Time of the first firing at this pose, seconds from the start of the run.
    pub time: f64,
}

/// One registered echo: the first echo that one transducer received after
/// one firing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Echo {
    /// Time the pulse was transmitted, seconds from the start of the run.
    pub time: f64,
    /// The [`PairPose::id`] of the pose this echo was measured at.
    pub pair_id: u32,
    /// Which transducer transmitted and which received.
    pub firing: Firing,
    /// Position of the transmitting transducer, metres.
    pub transmitter: Point2,
    /// Position of the receiving transducer, metres (equal to the transmitter
    /// for monostatic firings).
    pub receiver: Point2,
    /// Centre of the pair, metres.
    pub pair_position: Point2,
    /// Line of sight of the pair, radians counter-clockwise from +x.
    pub bearing: f64,
    /// Half-beamwidth of the transducers, radians (thesis: 12.5 degrees).
    pub half_beamwidth: f64,
    /// Measured path length transmitter -> reflector -> receiver, metres
    /// (speed of sound times time of flight; twice the range for monostatic
    /// echoes).
    pub path_length: f64,
}

impl Echo {
    /// For a monostatic echo, the measured range (half the path); for a
    /// bistatic one, half the path as well, which is the ellipse's semi-major
    /// axis.
    pub fn range(&self) -> f64 {
        self.path_length / 2.0
    }

    /// Checks the fields that come from outside (a file, a robot) for values
    /// no processor can use: non-finite numbers, a negative path, a path
    /// shorter than the transducer separation, a half-beamwidth outside
    /// `(0, pi/2)`. Returns a description of the first problem found.
    pub fn validate(&self) -> Result<(), String> {
        let nums = [
            ("time", self.time),
            ("transmitter.x", self.transmitter.x),
            ("transmitter.y", self.transmitter.y),
            ("receiver.x", self.receiver.x),
            ("receiver.y", self.receiver.y),
            ("pair_position.x", self.pair_position.x),
            ("pair_position.y", self.pair_position.y),
            ("bearing", self.bearing),
            ("half_beamwidth", self.half_beamwidth),
            ("path_length", self.path_length),
        ];
        for (name, v) in nums {
            if !v.is_finite() {
                return Err(format!("{name} is not a finite number ({v})"));
            }
        }
        if self.path_length <= 0.0 {
            return Err(format!(
                "path_length must be positive, got {}",
                self.path_length
            ));
        }
        let separation = (self.receiver - self.transmitter).norm();
        if self.path_length <= separation {
            return Err(format!(
                "path_length {} is not longer than the transmitter-receiver distance {}",
                self.path_length, separation
            ));
        }
        if !(self.half_beamwidth > 0.0 && self.half_beamwidth < std::f64::consts::FRAC_PI_2) {
            return Err(format!(
                "half_beamwidth must lie in (0, pi/2) radians, got {}",
                self.half_beamwidth
            ));
        }
        Ok(())
    }
}
