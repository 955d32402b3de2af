//! ROS 2 bag -> arcmap echo set.
//!
//! One pass over the MCAP file collects the Range readings, the TF
//! transforms and the odometry; then each reading is checked under REP-117,
//! placed with TF at its `header.stamp`, and made a monostatic echo. See
//! `docs/ros2.md` for the rules and [`ImportCounts`] for what is counted.

use crate::cdr::CdrError;
use crate::msgs::{
    self, Range, TransformStamped, ODOMETRY_SCHEMA, RANGE_SCHEMA, TF_SCHEMA, ULTRASOUND,
};
use crate::tf::{LookupError, TfBuffer};
use arcmap_core::geometry::wrap_angle;
use arcmap_core::world::Scoring;
use arcmap_core::{
    Aabb, Echo, EchoSet, Firing, PairPose, PlannerKind, Point2, Scenario, SensorParams, World,
};
use std::collections::{BTreeMap, BTreeSet};
use std::io::Read;
use std::path::Path;

/// The schema encoding of ROS 2 message definitions in MCAP.
pub const ROS2_SCHEMA_ENCODING: &str = "ros2msg";
/// The message encoding of ROS 2 messages in MCAP.
pub const CDR_ENCODING: &str = "cdr";
/// Fixed frames tried, in order, when none is given.
pub const DEFAULT_FIXED_FRAMES: [&str; 2] = ["odom", "map"];

/// What to import.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ImportOptions {
    /// The Range topics to read; empty means every `sensor_msgs/msg/Range`
    /// topic of the bag.
    pub range_topics: Vec<String>,
    /// The frame the echoes are placed in; `None` means `odom` if TF names
    /// it, else `map`.
    pub fixed_frame: Option<String>,
}

/// Where the sensor poses came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PoseSource {
    /// `/tf` (dynamic) and `/tf_static` transforms.
    Tf,
    /// `nav_msgs/msg/Odometry` on this topic plus the static transforms,
    /// used when the bag has no dynamic TF.
    Odometry(String),
    /// Static transforms only (a robot that stands still).
    StaticTf,
}

impl std::fmt::Display for PoseSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PoseSource::Tf => f.write_str("tf"),
            PoseSource::Odometry(t) => write!(f, "odometry {t} + tf_static"),
            PoseSource::StaticTf => f.write_str("tf_static"),
        }
    }
}

/// What happened to every Range reading and transform. Each Range message
/// of the selected topics lands in exactly one of the reading counters,
/// checked in this order: `not_ultrasound`, `bad_field_of_view`, `nan`,
/// `too_close`, `no_return`, `invalid` (limits), `out_of_limits`,
/// `invalid` (a zero range), `no_pose`, `echoes`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ImportCounts {
    /// Range messages read on the selected topics.
    pub range_messages: usize,
    /// Readings that became echoes.
    pub echoes: usize,
    /// `radiation_type` other than ULTRASOUND (skipped).
    pub not_ultrasound: usize,
    /// `field_of_view` not in `(0, pi)` or not finite: no beam to draw
    /// (skipped).
    pub bad_field_of_view: usize,
    /// `range` NaN: an invalid reading (REP-117).
    pub nan: usize,
    /// `range` -inf: an object too close to measure (REP-117).
    pub too_close: usize,
    /// `range` +inf: no return within `max_range` (REP-117).
    pub no_return: usize,
    /// A finite `range` outside `[min_range, max_range]`: a miss (REP-117).
    pub out_of_limits: usize,
    /// Limits that are not finite or not ordered, or a range of zero.
    pub invalid: usize,
    /// No pose: the reading's time is outside the span of a dynamic
    /// transform on its chain (never extrapolated), or the sensor's x axis
    /// is vertical.
    pub no_pose: usize,
    /// Transforms (TF or odometry) added to the buffer.
    pub transforms: usize,
    /// Transforms refused (non-finite, zero quaternion, a second parent, an
    /// edge both static and dynamic, empty frame names).
    pub transforms_rejected: usize,
}

impl std::fmt::Display for ImportCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} range readings: {} echoes, {} +inf (no return), {} -inf (too close), {} NaN, \
             {} outside [min_range, max_range], {} invalid, {} not ultrasound, \
             {} bad field of view, {} without a pose (outside the TF span); \
             {} transforms ({} rejected)",
            self.range_messages,
            self.echoes,
            self.no_return,
            self.too_close,
            self.nan,
            self.out_of_limits,
            self.invalid,
            self.not_ultrasound,
            self.bad_field_of_view,
            self.no_pose,
            self.transforms,
            self.transforms_rejected
        )
    }
}

/// Where an imported set came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Provenance {
    /// The bag, as given.
    pub bag: String,
    /// The Range topics read, sorted.
    pub range_topics: Vec<String>,
    /// The frame echoes are placed in.
    pub fixed_frame: String,
    /// Where the poses came from.
    pub pose_source: PoseSource,
}

impl std::fmt::Display for Provenance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "ros2 bag {} (topics {}; fixed frame {}; poses from {})",
            self.bag,
            self.range_topics.join(", "),
            self.fixed_frame,
            self.pose_source
        )
    }
}

/// An imported bag: the echo set, the counts, the provenance.
#[derive(Debug, Clone, PartialEq)]
pub struct Import {
    /// The echoes. Its world is empty (a bag has no truth): its name is the
    /// [`Provenance`] followed by the [`ImportCounts`], its bounds enclose
    /// every sensor position grown by its range; the planner is
    /// [`PlannerKind::Given`], one [`PairPose`] per echo.
    pub set: EchoSet,
    /// What happened to every reading.
    pub counts: ImportCounts,
    /// Where it came from.
    pub provenance: Provenance,
}

/// Why a bag could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// Reading the file failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The input is not MCAP.
    #[error("not an MCAP file: {0}")]
    NotMcap(String),
    /// The MCAP ends early or fails its checks.
    #[error("the bag is truncated or corrupt: {0}")]
    Corrupt(String),
    /// No usable Range channel.
    #[error("no sensor_msgs/Range or arcmap echoes: topics are {}", topic_list(.0))]
    NoRange(Vec<(String, String)>),
    /// The input is an arcmap echo log already, not a ROS 2 bag.
    #[error("it is an arcmap echo log already (topic {0}), not a ROS 2 bag: give it to process or inspect as it is")]
    AlreadyEchoLog(String),
    /// A `--range-topic` that is not a Range topic of the bag.
    #[error("'{topic}' is not a sensor_msgs/msg/Range topic of the bag (Range topics: {})", .range_topics.join(", "))]
    NotARangeTopic {
        /// The topic asked for.
        topic: String,
        /// The Range topics there are.
        range_topics: Vec<String>,
    },
    /// A message does not decode.
    #[error("message {index} on {topic} ({schema}) does not decode: {reason}")]
    Decode {
        /// Its topic.
        topic: String,
        /// Its schema name.
        schema: String,
        /// Its 0-based index among that topic's messages.
        index: usize,
        /// What is wrong (not a `source`: the message already says it, and
        /// the CLI prints the whole chain).
        reason: CdrError,
    },
    /// No fixed frame: the one given, or `odom` and `map`, is not in TF.
    #[error("fixed frame {} is not in TF (frames: {})", .tried.join(" or "), none_if_empty(.frames))]
    NoFixedFrame {
        /// The frames tried.
        tried: Vec<String>,
        /// The frames TF names.
        frames: Vec<String>,
    },
    /// A Range frame that TF cannot place in the fixed frame.
    #[error("cannot place frame '{frame}' of {topic} in '{fixed}': {reason} (TF frames: {})", none_if_empty(.frames))]
    Frame {
        /// The Range's `header.frame_id`.
        frame: String,
        /// Its topic.
        topic: String,
        /// The fixed frame.
        fixed: String,
        /// The TF frames.
        frames: Vec<String>,
        /// Unknown frame, loop or separate trees (boxed: keeps the error
        /// small).
        reason: Box<LookupError>,
    },
    /// More echoes than an echo log numbers.
    #[error("too many readings ({0})")]
    TooMany(usize),
}

fn topic_list(topics: &[(String, String)]) -> String {
    if topics.is_empty() {
        return "none".into();
    }
    topics
        .iter()
        .map(|(t, s)| format!("{t} ({s})"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Frames shown in an error line; a big robot's TF tree has hundreds.
const FRAMES_SHOWN: usize = 16;

fn none_if_empty(v: &[String]) -> String {
    match v.len() {
        0 => "none".into(),
        n if n <= FRAMES_SHOWN => v.join(", "),
        n => format!(
            "{}, ... ({} more)",
            v[..FRAMES_SHOWN].join(", "),
            n - FRAMES_SHOWN
        ),
    }
}

fn mcap_error(e: mcap::McapError, total: u64) -> ImportError {
    use mcap::McapError as M;
    match e {
        M::BadMagic => ImportError::NotMcap("its first bytes are not the MCAP magic".into()),
        M::UnexpectedEof if total < mcap::MAGIC.len() as u64 => {
            ImportError::NotMcap(format!("the input is only {total} bytes long"))
        }
        M::UnexpectedEof => ImportError::Corrupt(format!(
            "it ends in the middle of a record after {total} bytes"
        )),
        M::Io(io) => ImportError::Io(io),
        other => ImportError::Corrupt(other.to_string()),
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Range,
    Tf { is_static: bool },
    Odometry,
    Other,
}

#[derive(Debug)]
struct ChannelInfo {
    topic: String,
    schema: String,
    kind: Kind,
    messages: usize,
}

/// Everything one pass over the bag collects.
#[derive(Debug, Default)]
struct Collected {
    schemas: BTreeMap<u16, (String, String)>,
    channels: BTreeMap<u16, ChannelInfo>,
    /// (topic, reading) in log order.
    ranges: Vec<(String, Range)>,
    tf: Vec<(TransformStamped, bool)>,
    /// (topic, transform) in log order.
    odometry: Vec<(String, TransformStamped)>,
}

impl Collected {
    fn on_record(&mut self, record: mcap::records::Record<'_>) -> Result<(), ImportError> {
        use mcap::records::Record;
        match record {
            Record::Schema { header, .. } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(ch) => {
                let (schema, encoding) =
                    self.schemas.get(&ch.schema_id).cloned().unwrap_or_default();
                let ros = encoding == ROS2_SCHEMA_ENCODING && ch.message_encoding == CDR_ENCODING;
                // Namespaced robots publish on e.g. /robot1/tf_static.
                let is_static = ch.topic == "/tf_static" || ch.topic.ends_with("/tf_static");
                let kind = match schema.as_str() {
                    RANGE_SCHEMA if ros => Kind::Range,
                    TF_SCHEMA if ros => Kind::Tf { is_static },
                    ODOMETRY_SCHEMA if ros => Kind::Odometry,
                    _ => Kind::Other,
                };
                let schema = if schema.is_empty() {
                    format!("no schema, {}", ch.message_encoding)
                } else {
                    schema
                };
                self.channels.insert(
                    ch.id,
                    ChannelInfo {
                        topic: ch.topic,
                        schema,
                        kind,
                        messages: 0,
                    },
                );
            }
            Record::Message { header, data } => {
                let Some(ch) = self.channels.get_mut(&header.channel_id) else {
                    return Ok(());
                };
                let index = ch.messages;
                ch.messages += 1;
                let fail = |reason| ImportError::Decode {
                    topic: ch.topic.clone(),
                    schema: ch.schema.clone(),
                    index,
                    reason,
                };
                match ch.kind {
                    Kind::Range => {
                        let r = msgs::decode_range(&data).map_err(fail)?;
                        self.ranges.push((ch.topic.clone(), r));
                    }
                    Kind::Tf { is_static } => {
                        let ts = msgs::decode_tf_message(&data).map_err(fail)?;
                        self.tf.extend(ts.into_iter().map(|t| (t, is_static)));
                    }
                    Kind::Odometry => {
                        let t = msgs::decode_odometry(&data).map_err(fail)?;
                        self.odometry.push((ch.topic.clone(), t));
                    }
                    Kind::Other => {}
                }
            }
            _ => {}
        }
        Ok(())
    }
}

fn collect<R: Read>(r: R) -> Result<Collected, ImportError> {
    let mut out = Collected::default();
    arcmap_core::echolog::read_mcap_records(
        r,
        false,
        Some(decompress),
        |record| out.on_record(record),
        |e, seen| mcap_error(e, seen.total),
    )?;
    Ok(out)
}

/// A zstd or lz4 chunk's records, at most `size + 1` bytes of them (the
/// caller compares with `size`): a stream that claims more is cut, not
/// allocated.
fn decompress(compression: &str, data: &[u8], size: usize) -> Result<Vec<u8>, mcap::McapError> {
    use std::io::Read;
    let limit = size as u64 + 1;
    let mut out = Vec::new();
    let read = match compression {
        "zstd" => {
            zstd::stream::read::Decoder::new(data).and_then(|d| d.take(limit).read_to_end(&mut out))
        }
        "lz4" => lz4::Decoder::new(data).and_then(|d| d.take(limit).read_to_end(&mut out)),
        other => return Err(mcap::McapError::UnsupportedCompression(other.to_string())),
    };
    read.map_err(|e| mcap::McapError::DecompressionError(format!("{compression} chunk: {e}")))?;
    Ok(out)
}

/// What REP-117 and arcmap make of one reading's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    Valid,
    NotUltrasound,
    BadFieldOfView,
    Nan,
    TooClose,
    NoReturn,
    OutOfLimits,
    Invalid,
}

impl ImportCounts {
    /// The counter a reading that is not an echo goes to; `None` for a
    /// valid one.
    fn skip_counter(&mut self, v: Verdict) -> Option<&mut usize> {
        Some(match v {
            Verdict::Valid => return None,
            Verdict::NotUltrasound => &mut self.not_ultrasound,
            Verdict::BadFieldOfView => &mut self.bad_field_of_view,
            Verdict::Nan => &mut self.nan,
            Verdict::TooClose => &mut self.too_close,
            Verdict::NoReturn => &mut self.no_return,
            Verdict::OutOfLimits => &mut self.out_of_limits,
            Verdict::Invalid => &mut self.invalid,
        })
    }
}

fn judge(r: &Range) -> Verdict {
    let fov = r.field_of_view;
    if r.radiation_type != ULTRASOUND {
        return Verdict::NotUltrasound;
    }
    // The half-beamwidth must lie in (0, pi/2) for an arc to be drawn.
    if !(fov.is_finite() && fov > 0.0 && f64::from(fov) < std::f64::consts::PI) {
        return Verdict::BadFieldOfView;
    }
    let (v, lo, hi) = (r.range, r.min_range, r.max_range);
    if v.is_nan() {
        return Verdict::Nan;
    }
    if v == f32::NEG_INFINITY {
        return Verdict::TooClose;
    }
    if v == f32::INFINITY {
        return Verdict::NoReturn;
    }
    if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi) {
        return Verdict::Invalid;
    }
    if v < lo || v > hi {
        return Verdict::OutOfLimits;
    }
    if v <= 0.0 {
        return Verdict::Invalid;
    }
    Verdict::Valid
}

/// Imports the bag at `path`.
pub fn import_file(path: impl AsRef<Path>, options: &ImportOptions) -> Result<Import, ImportError> {
    let path = path.as_ref();
    let f = std::fs::File::open(path)?;
    import(
        std::io::BufReader::new(f),
        &path.display().to_string(),
        options,
    )
}

/// Imports a bag read from `r` (a file, standard input); `name` is how the
/// provenance names it.
///
/// Errors: input that is not MCAP or is truncated or corrupt; no Range
/// topic (or a `--range-topic` that is not one); a message that does not
/// decode; no fixed frame in TF; a Range frame that TF never names, that
/// lies in another tree than the fixed frame, or whose chain has a loop.
/// Readings that REP-117 says are not echoes, and readings outside the TF
/// span, are counted in [`ImportCounts`], not errors.
pub fn import<R: Read>(r: R, name: &str, options: &ImportOptions) -> Result<Import, ImportError> {
    let c = collect(r)?;
    let range_topics: BTreeSet<String> = c
        .channels
        .values()
        .filter(|ch| ch.kind == Kind::Range)
        .map(|ch| ch.topic.clone())
        .collect();
    if range_topics.is_empty() {
        if let Some(ch) = c
            .channels
            .values()
            .find(|ch| ch.topic == arcmap_core::echolog::ECHO_TOPIC)
        {
            return Err(ImportError::AlreadyEchoLog(ch.topic.clone()));
        }
        let topics: BTreeSet<(String, String)> = c
            .channels
            .values()
            .map(|ch| (ch.topic.clone(), ch.schema.clone()))
            .collect();
        return Err(ImportError::NoRange(topics.into_iter().collect()));
    }
    let selected: BTreeSet<String> = if options.range_topics.is_empty() {
        range_topics.clone()
    } else {
        let mut s = BTreeSet::new();
        for t in &options.range_topics {
            if !range_topics.contains(t) {
                return Err(ImportError::NotARangeTopic {
                    topic: t.clone(),
                    range_topics: range_topics.iter().cloned().collect(),
                });
            }
            s.insert(t.clone());
        }
        s
    };

    let mut counts = ImportCounts::default();
    let mut tf = TfBuffer::new();
    for (t, is_static) in &c.tf {
        match tf.add(t, *is_static) {
            Ok(()) => counts.transforms += 1,
            Err(_) => counts.transforms_rejected += 1,
        }
    }
    let mut pose_source = if tf.has_dynamic() {
        PoseSource::Tf
    } else {
        PoseSource::StaticTf
    };
    if !tf.has_dynamic() {
        // The first odometry topic by name, so that a bag with wheel and
        // filtered odometry gives the same set every time.
        if let Some(topic) = c.odometry.iter().map(|(t, _)| t).min().cloned() {
            for (_, t) in c.odometry.iter().filter(|(t, _)| *t == topic) {
                match tf.add(t, false) {
                    Ok(()) => counts.transforms += 1,
                    Err(_) => counts.transforms_rejected += 1,
                }
            }
            pose_source = PoseSource::Odometry(topic);
        }
    }
    tf.finish();
    let frames = || tf.frames().map(str::to_owned).collect::<Vec<_>>();
    let fixed = match &options.fixed_frame {
        Some(f) if tf.knows(f) => f.clone(),
        Some(f) => {
            return Err(ImportError::NoFixedFrame {
                tried: vec![f.clone()],
                frames: frames(),
            })
        }
        None => match DEFAULT_FIXED_FRAMES.iter().find(|f| tf.knows(f)) {
            Some(f) => f.to_string(),
            None => {
                return Err(ImportError::NoFixedFrame {
                    tried: DEFAULT_FIXED_FRAMES.iter().map(|f| f.to_string()).collect(),
                    frames: frames(),
                })
            }
        },
    };

    // Order by stamp, then topic, then log order: deterministic, and the
    // order the readings were taken in.
    let mut readings: Vec<&(String, Range)> = c
        .ranges
        .iter()
        .filter(|(t, _)| selected.contains(t))
        .collect();
    readings.sort_by(|a, b| (a.1.header.stamp_ns, &a.0).cmp(&(b.1.header.stamp_ns, &b.0)));
    counts.range_messages = readings.len();
    let t0 = readings.first().map_or(0, |r| r.1.header.stamp_ns);
    let mut checked: BTreeSet<&str> = BTreeSet::new();
    let mut echoes = Vec::new();
    let mut poses = Vec::new();
    // The longest `max_range` of the readings taken: the sensor's reach.
    let mut max_range = 0.0f64;
    for (topic, r) in readings {
        if let Some(skipped) = counts.skip_counter(judge(r)) {
            *skipped += 1;
            continue;
        }
        let frame = r.header.frame_id.as_str();
        // A frame TF cannot place at any time is an error, not a skip: a
        // whole sensor would vanish from the map without a word.
        if !checked.contains(frame) {
            tf.chain(&fixed, frame)
                .map_err(|source| ImportError::Frame {
                    frame: frame.to_string(),
                    topic: topic.clone(),
                    fixed: fixed.clone(),
                    frames: frames(),
                    reason: Box::new(source),
                })?;
            checked.insert(frame);
        }
        let pose = match tf.pose2(&fixed, frame, r.header.stamp_ns) {
            Ok(p) => p,
            Err(LookupError::OutsideSpan { .. } | LookupError::Vertical(_)) => {
                counts.no_pose += 1;
                continue;
            }
            Err(source) => {
                return Err(ImportError::Frame {
                    frame: frame.to_string(),
                    topic: topic.clone(),
                    fixed: fixed.clone(),
                    frames: frames(),
                    reason: Box::new(source),
                })
            }
        };
        let id = u32::try_from(echoes.len()).map_err(|_| ImportError::TooMany(echoes.len()))?;
        let time = (r.header.stamp_ns - t0) as f64 * 1e-9;
        let at = Point2::new(pose.x, pose.y);
        let bearing = wrap_angle(pose.yaw);
        // From the public fields, as arcmap-core has no constructor yet (see
        // the crate docs).
        let echo = Echo {
            time,
            pair_id: id,
            firing: Firing::Aa,
            transmitter: at,
            receiver: at,
            pair_position: at,
            bearing,
            half_beamwidth: f64::from(r.field_of_view) / 2.0,
            path_length: 2.0 * f64::from(r.range),
        };
        if echo.validate().is_err() {
            counts.invalid += 1;
            continue;
        }
        // Finite and at least the range (`judge`).
        max_range = max_range.max(f64::from(r.max_range));
        poses.push(PairPose {
            id,
            position: at,
            bearing,
            time,
        });
        echoes.push(echo);
    }
    counts.echoes = echoes.len();

    let provenance = Provenance {
        bag: name.to_string(),
        range_topics: selected.into_iter().collect(),
        fixed_frame: fixed,
        pose_source,
    };
    let default = SensorParams::default();
    let sensor = SensorParams {
        // Single transducers, not a pair.
        separation: 0.0,
        half_beamwidth: echoes
            .first()
            .map_or(default.half_beamwidth, |e| e.half_beamwidth),
        // The recording window that holds the longest `max_range`, so that
        // `SensorParams::reach` (DM's window on large worlds) is the
        // sensor's, as the export writes it.
        record_length: if max_range > 0.0 {
            2.0 * max_range / default.speed_of_sound
        } else {
            default.record_length
        },
        ..default
    };
    let world = World {
        name: format!("{provenance}: {counts}"),
        bounds: bounds(&echoes),
        segments: Vec::new(),
        solids: Vec::new(),
        scoring: Scoring::None,
    };
    let set = EchoSet {
        scenario: Scenario {
            world,
            planner: PlannerKind::Given,
            sensor,
            seed: 0,
            arcmap_version: env!("CARGO_PKG_VERSION").to_string(),
            poses,
        },
        echoes,
    };
    Ok(Import {
        set,
        counts,
        provenance,
    })
}

/// The box around every sensor position grown by its range; a 1 m box at
/// the origin when there is no echo.
fn bounds(echoes: &[Echo]) -> Aabb {
    let mut b: Option<(f64, f64, f64, f64)> = None;
    for e in echoes {
        let (p, r) = (e.transmitter, e.range());
        let (x0, y0, x1, y1) = (p.x - r, p.y - r, p.x + r, p.y + r);
        b = Some(match b {
            None => (x0, y0, x1, y1),
            Some((a, c, d, f)) => (a.min(x0), c.min(y0), d.max(x1), f.max(y1)),
        });
    }
    let (x0, y0, x1, y1) = b.unwrap_or((-0.5, -0.5, 0.5, 0.5));
    Aabb::new((x0, y0), (x1, y1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::tests::{range_msg, tf_msg};

    /// A bag written by the `mcap` crate (the interop tests use Python's).
    /// `Some(None)` is uncompressed chunks, `None` no chunks at all.
    pub(crate) fn bag(
        compression: Option<Option<mcap::Compression>>,
        ranges: &[(&str, Vec<u8>)],
        tf: &[(&str, Vec<u8>)],
    ) -> Vec<u8> {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::WriteOptions::new()
                .use_chunks(compression.is_some())
                .compression(compression.flatten())
                .profile("ros2")
                .create(&mut buf)
                .unwrap();
            let range_schema = w.add_schema(RANGE_SCHEMA, "ros2msg", b"").unwrap();
            let tf_schema = w.add_schema(TF_SCHEMA, "ros2msg", b"").unwrap();
            let mut chans = BTreeMap::new();
            let mut seq = 0;
            let mut put = |w: &mut mcap::Writer<_>, topic: &str, schema, data: &[u8]| {
                let id = *chans.entry(topic.to_string()).or_insert_with(|| {
                    w.add_channel(schema, topic, "cdr", &BTreeMap::new())
                        .unwrap()
                });
                seq += 1;
                w.write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id: id,
                        sequence: seq,
                        log_time: seq as u64,
                        publish_time: seq as u64,
                    },
                    data,
                )
                .unwrap();
            };
            for (topic, m) in tf {
                put(&mut w, topic, tf_schema, m);
            }
            for (topic, m) in ranges {
                put(&mut w, topic, range_schema, m);
            }
            w.finish().unwrap();
        }
        buf.into_inner()
    }

    const S: i64 = 1_000_000_000;

    fn robot_tf() -> Vec<(&'static str, Vec<u8>)> {
        vec![
            (
                "/tf_static",
                tf_msg(true, &[(0, "base_link", "sonar", 0.2, 0.0, 0.0)]),
            ),
            (
                "/tf",
                tf_msg(false, &[(10 * S, "odom", "base_link", 0.0, 0.0, 0.0)]),
            ),
            (
                "/tf",
                tf_msg(false, &[(12 * S, "odom", "base_link", 2.0, 0.0, 0.0)]),
            ),
        ]
    }

    #[test]
    fn every_reading_is_counted_once_and_valid_ones_are_echoes() {
        let fov = 0.4;
        let ranges = vec![
            ("/sonar", range_msg(true, 11 * S, "sonar", fov, 1.0)),
            (
                "/sonar",
                range_msg(false, 11 * S, "sonar", fov, f32::INFINITY),
            ),
            (
                "/sonar",
                range_msg(true, 11 * S, "sonar", fov, f32::NEG_INFINITY),
            ),
            ("/sonar", range_msg(true, 11 * S, "sonar", fov, f32::NAN)),
            ("/sonar", range_msg(true, 11 * S, "sonar", fov, 9.0)),
            ("/sonar", range_msg(true, 11 * S, "sonar", -0.1, 1.0)),
            ("/sonar", range_msg(true, 13 * S, "sonar", fov, 1.0)),
        ];
        for compression in [
            None,
            Some(None),
            Some(Some(mcap::Compression::Zstd)),
            Some(Some(mcap::Compression::Lz4)),
        ] {
            let b = bag(compression, &ranges, &robot_tf());
            let imp = import(&b[..], "test.mcap", &ImportOptions::default()).unwrap();
            let c = imp.counts;
            assert_eq!(c.range_messages, 7);
            assert_eq!(
                (c.echoes, c.no_return, c.too_close, c.nan, c.out_of_limits),
                (1, 1, 1, 1, 1)
            );
            assert_eq!((c.bad_field_of_view, c.no_pose, c.transforms), (1, 1, 3));
            let e = imp.set.echoes[0];
            // Base halfway at (1, 0), sonar 0.2 m ahead.
            assert!((e.transmitter.x - 1.2).abs() < 1e-9, "{e:?}");
            assert_eq!(e.transmitter, e.receiver);
            assert_eq!(e.path_length, 2.0);
            assert!((e.half_beamwidth - f64::from(0.4f32) / 2.0).abs() < 1e-12);
            // The readings' max_range, 4 m, is the sensor's reach.
            let reach = imp.set.scenario.sensor.reach();
            assert!((reach - 4.0).abs() < 1e-12, "{reach}");
            assert_eq!(imp.provenance.fixed_frame, "odom");
            assert_eq!(imp.provenance.pose_source, PoseSource::Tf);
            assert!(imp
                .set
                .scenario
                .world
                .name
                .starts_with("ros2 bag test.mcap"));
        }
    }

    #[test]
    fn bad_bags_are_clean_errors() {
        let good = bag(
            Some(Some(mcap::Compression::Zstd)),
            &[("/sonar", range_msg(true, 11 * S, "sonar", 0.4, 1.0))],
            &robot_tf(),
        );
        for n in [0, 5, 8, good.len() / 2, good.len() - 3] {
            let e = import(&good[..n], "t", &ImportOptions::default()).unwrap_err();
            assert!(
                matches!(e, ImportError::NotMcap(_) | ImportError::Corrupt(_)),
                "{n}: {e}"
            );
        }
        let unknown = bag(
            None,
            &[("/sonar", range_msg(true, 11 * S, "ghost", 0.4, 1.0))],
            &robot_tf(),
        );
        let e = import(&unknown[..], "t", &ImportOptions::default()).unwrap_err();
        assert!(
            e.to_string().starts_with(
                "cannot place frame 'ghost' of /sonar in 'odom': frame 'ghost' is not named"
            ),
            "{e}"
        );
        let no_range = bag(None, &[], &robot_tf());
        let e = import(&no_range[..], "t", &ImportOptions::default()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "no sensor_msgs/Range or arcmap echoes: topics are /tf (tf2_msgs/msg/TFMessage), /tf_static (tf2_msgs/msg/TFMessage)"
        );
        let opts = ImportOptions {
            range_topics: vec!["/tf".into()],
            fixed_frame: None,
        };
        assert!(matches!(
            import(&unknown[..], "t", &opts),
            Err(ImportError::NotARangeTopic { .. })
        ));
        let opts = ImportOptions {
            range_topics: vec![],
            fixed_frame: Some("world".into()),
        };
        assert!(matches!(
            import(&unknown[..], "t", &opts),
            Err(ImportError::NoFixedFrame { .. })
        ));
    }

    #[test]
    fn long_frame_lists_are_cut() {
        let frames: Vec<String> = (0..20).map(|i| format!("f{i:02}")).collect();
        let shown = none_if_empty(&frames);
        assert!(shown.starts_with("f00, f01, "), "{shown}");
        assert!(shown.ends_with("f15, ... (4 more)"), "{shown}");
        assert_eq!(none_if_empty(&frames[..2]), "f00, f01");
        assert_eq!(none_if_empty(&[]), "none");
    }

    #[test]
    fn a_malformed_message_names_its_topic() {
        let mut m = range_msg(true, 11 * S, "sonar", 0.4, 1.0);
        m.truncate(m.len() - 2);
        let b = bag(None, &[("/sonar", m)], &robot_tf());
        let e = import(&b[..], "t", &ImportOptions::default()).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("message 0 on /sonar (sensor_msgs/msg/Range) does not decode"),
            "{e}"
        );
    }
}
