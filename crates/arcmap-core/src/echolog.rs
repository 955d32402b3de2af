//! The echo log: an [`EchoSet`] as an [MCAP](https://mcap.dev/spec) file.
//!
//! The thesis has no file format (its MATLAB keeps echoes in workspace
//! variables); this is arcmap's own, chosen so that third-party tools
//! (Foxglove, the Python `mcap` package) can open a log without arcmap.
//! `docs/echo-log.md` is the full specification; in short:
//!
//! - one channel, topic [`ECHO_TOPIC`] (`/arcmap/echoes`), message encoding
//!   `json`, with a schema of encoding `jsonschema` ([`ECHO_SCHEMA`]) that
//!   describes one echo message;
//! - one message per echo, in the set's order; `sequence` is the echo's index,
//!   `log_time` and `publish_time` are the echo's `time` in nanoseconds
//!   (negative times are clamped to 0 there; the JSON `time` is exact);
//! - the scenario as one Metadata record named [`SCENARIO_METADATA`]
//!   (`arcmap.scenario`) with the full scenario JSON under `scenario` and
//!   readable copies of the world name, planner, seed, arcmap version, format
//!   version and counts, written before any message so a streaming reader
//!   knows the world first.
//!
//! Choices:
//! - Chunked, uncompressed (compression is set off explicitly, so enabling a
//!   compression feature of the `mcap` crate elsewhere cannot change the
//!   bytes). Files and streams go through one writer path (`NoSeek` with
//!   seeking disabled), so a log written to a file and one written to a pipe
//!   are the same bytes; nothing depends on the clock.
//! - Numbers are written with serde_json's shortest round-trip form and read
//!   with its `float_roundtrip` parser, so `read(write(set)) == set` exactly:
//!   processing a log gives the same map as processing the set in memory.
//!   A message laid out byte for byte as the writer lays it out is read
//!   without serde, by a direct reader that gives the same bits (correctly
//!   rounded numbers); any other message goes through serde_json as before.
//! - Reading is streaming (a sans-io reader fed in bounded pieces), so a
//!   corrupt length field cannot make the reader allocate more than the input
//!   holds, and `stdin` works. CRCs of chunks, data and summary are checked.
//! - Messages on other topics are skipped, so a log may carry more than
//!   arcmap's channel; a log without the channel or the scenario is refused.
//!
//! ```
//! use arcmap_core::echolog::{read_echo_set, write_echo_set_stream};
//! use arcmap_core::{Echo, EchoSet, Firing, PlannerKind, Point2, Scenario, SensorParams, World};
//! # use arcmap_core::{geometry::Aabb, world::Scoring};
//! let a = Point2::new(1.0, 1.0);
//! let set = EchoSet {
//!     scenario: Scenario {
//!         world: World { name: "empty".into(), bounds: Aabb::new((0.0, 0.0), (2.0, 2.0)),
//!                        segments: vec![], solids: vec![], scoring: Scoring::None },
//!         planner: PlannerKind::Given,
//!         sensor: SensorParams::default(),
//!         seed: 0,
//!         arcmap_version: arcmap_core::VERSION.into(),
//!         poses: vec![],
//!     },
//!     echoes: vec![Echo { time: 0.0, pair_id: 0, firing: Firing::Aa, transmitter: a,
//!                         receiver: a, pair_position: a, bearing: 0.0,
//!                         half_beamwidth: 0.218, path_length: 1.5 }],
//! };
//! let mut log = Vec::new();                 // or a File, or stdout
//! write_echo_set_stream(&set, &mut log)?;
//! assert_eq!(read_echo_set(&log[..])?, set); // or a File, or stdin
//! # Ok::<(), arcmap_core::echolog::EchoLogError>(())
//! ```

use crate::echo::{Echo, Firing, PairPose};
use crate::geometry::Point2;
use crate::scenario::EchoSet;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::Path;

/// Topic of the echo channel.
pub const ECHO_TOPIC: &str = "/arcmap/echoes";
/// Name of the echo schema.
pub const ECHO_SCHEMA_NAME: &str = "arcmap.Echo";
/// Name of the Metadata record that holds the scenario.
pub const SCENARIO_METADATA: &str = "arcmap.scenario";
/// Version of the log format this module writes and reads. Raised when a
/// change would make old readers misread new logs.
pub const FORMAT_VERSION: u32 = 1;

/// The JSON Schema (draft 2020-12) of one echo message.
pub const ECHO_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "arcmap.Echo",
  "description": "One registered echo: the first echo one transducer of the pair received after one firing. World frame: x right, y up, metres; angles in radians counter-clockwise from +x.",
  "type": "object",
  "properties": {
    "time": { "type": "number", "description": "Time the pulse was transmitted, seconds from the start of the run." },
    "pair_id": { "type": "integer", "minimum": 0, "description": "Index of the pair pose (scenario.poses) this echo was measured at." },
    "firing": { "type": "string", "enum": ["aa", "ab", "ba", "bb"], "description": "Transmitter and receiver: aa and bb monostatic, ab and ba bistatic (a transmits, b receives; b transmits, a receives)." },
    "transmitter": { "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2, "description": "Position [x, y] of the transmitting transducer, metres." },
    "receiver": { "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2, "description": "Position [x, y] of the receiving transducer, metres (equal to the transmitter for aa and bb)." },
    "pair_position": { "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2, "description": "Position [x, y] of the centre of the pair, metres." },
    "bearing": { "type": "number", "description": "Line of sight of the pair, radians counter-clockwise from +x." },
    "half_beamwidth": { "type": "number", "exclusiveMinimum": 0, "description": "Half-beamwidth of the transducers, radians." },
    "path_length": { "type": "number", "exclusiveMinimum": 0, "description": "Measured path length transmitter -> reflector -> receiver, metres (speed of sound times time of flight)." },
    "range": { "type": "number", "description": "path_length / 2, metres: the range of a monostatic echo, the semi-major axis of a bistatic one. Informative; readers use path_length." }
  },
  "required": ["time", "pair_id", "firing", "transmitter", "receiver", "pair_position", "bearing", "half_beamwidth", "path_length"]
}"#;

/// Why an echo log could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum EchoLogError {
    /// Reading or writing the underlying file or stream failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The input does not start with the MCAP magic bytes.
    #[error("not an MCAP file: {0}")]
    NotMcap(String),
    /// The input is an MCAP file but ends early or fails its checks.
    #[error("the MCAP file is truncated or corrupt: {0}")]
    Corrupt(String),
    /// A well-formed MCAP file that is not an arcmap echo log.
    #[error("an MCAP without arcmap echoes: {0}")]
    NotAnEchoLog(String),
    /// The log was written by a newer (or unknown) version of the format.
    #[error(
        "unsupported echo-log format version '{found}' (this arcmap reads version {supported})"
    )]
    UnsupportedVersion {
        /// The version found in the log.
        found: String,
        /// The version this build reads.
        supported: u32,
    },
    /// The scenario metadata is missing a key or does not parse.
    #[error("invalid scenario metadata: {0}")]
    InvalidScenario(String),
    /// An echo message does not parse or fails [`Echo::validate`].
    #[error("echo message {index}: {reason}")]
    InvalidEcho {
        /// 0-based index of the echo message in the log (its `sequence`
        /// for logs written by arcmap).
        index: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// The set cannot be written (e.g. an invalid echo, too many echoes).
    #[error("cannot write the echo log: {0}")]
    Unwritable(String),
}

/// One echo message as it is stored: its own type, so that the log format
/// does not change when [`Echo`] gains a field.
#[derive(Debug, Serialize, Deserialize)]
struct EchoMessage {
    time: f64,
    pair_id: u32,
    firing: Firing,
    transmitter: [f64; 2],
    receiver: [f64; 2],
    pair_position: [f64; 2],
    bearing: f64,
    half_beamwidth: f64,
    path_length: f64,
    #[serde(default, skip_deserializing)]
    range: f64,
}

impl EchoMessage {
    fn from_echo(e: &Echo) -> Self {
        EchoMessage {
            time: e.time,
            pair_id: e.pair_id,
            firing: e.firing,
            transmitter: [e.transmitter.x, e.transmitter.y],
            receiver: [e.receiver.x, e.receiver.y],
            pair_position: [e.pair_position.x, e.pair_position.y],
            bearing: e.bearing,
            half_beamwidth: e.half_beamwidth,
            path_length: e.path_length,
            range: e.range(),
        }
    }

    fn into_echo(self) -> Echo {
        let p = |a: [f64; 2]| Point2::new(a[0], a[1]);
        Echo {
            time: self.time,
            pair_id: self.pair_id,
            firing: self.firing,
            transmitter: p(self.transmitter),
            receiver: p(self.receiver),
            pair_position: p(self.pair_position),
            bearing: self.bearing,
            half_beamwidth: self.half_beamwidth,
            path_length: self.path_length,
        }
    }
}

fn mcap_write_error(e: mcap::McapError) -> EchoLogError {
    match e {
        mcap::McapError::Io(io) => EchoLogError::Io(io),
        other => EchoLogError::Unwritable(other.to_string()),
    }
}

/// The Metadata record of a scenario: the full JSON and readable keys.
fn scenario_metadata(
    s: &Scenario,
    echo_count: usize,
) -> Result<BTreeMap<String, String>, EchoLogError> {
    let json = serde_json::to_string(s)
        .map_err(|e| EchoLogError::Unwritable(format!("scenario does not serialise: {e}")))?;
    let mut m = BTreeMap::new();
    m.insert("scenario".to_string(), json);
    m.insert("format_version".to_string(), FORMAT_VERSION.to_string());
    m.insert("world".to_string(), s.world.name.clone());
    m.insert("planner".to_string(), s.planner.short_name().to_string());
    m.insert("seed".to_string(), s.seed.to_string());
    m.insert(
        "sensor_model".to_string(),
        s.sensor.model.name().to_string(),
    );
    m.insert("arcmap_version".to_string(), s.arcmap_version.clone());
    m.insert("pose_count".to_string(), s.poses.len().to_string());
    m.insert("echo_count".to_string(), echo_count.to_string());
    Ok(m)
}

/// Writes `set` as an echo log to a seekable output (a file).
///
/// The writer does not seek: the bytes are exactly those of
/// [`write_echo_set_stream`], so a log is the same whether it went to a file
/// or through a pipe. Every echo is checked with [`Echo::validate`] first, so
/// arcmap never writes a log it would refuse to read.
pub fn write_echo_set<W: Write + std::io::Seek>(set: &EchoSet, w: W) -> Result<(), EchoLogError> {
    write_echo_set_stream(set, w)
}

/// Writes `set` as an echo log to a non-seekable output (stdout, a pipe, a
/// `Vec<u8>`). Same bytes for the same set, every time.
pub fn write_echo_set_stream<W: Write>(set: &EchoSet, w: W) -> Result<(), EchoLogError> {
    for (index, e) in set.echoes.iter().enumerate() {
        e.validate()
            .map_err(|err| err.to_string())
            .and_then(|()| check_pair_id(e, &set.scenario))
            .map_err(|reason| EchoLogError::Unwritable(format!("echo {index}: {reason}")))?;
    }
    if u32::try_from(set.echoes.len()).is_err() {
        return Err(EchoLogError::Unwritable(format!(
            "{} echoes do not fit the 32-bit message sequence",
            set.echoes.len()
        )));
    }
    let metadata = scenario_metadata(&set.scenario, set.echoes.len())?;
    let (mut writer, channel_id) = start_log(w, Some(metadata))?;
    let mut buf = Vec::with_capacity(512);
    for (index, e) in set.echoes.iter().enumerate() {
        write_echo_message(&mut writer, channel_id, index as u32, e, &mut buf)?;
    }
    finish_log(writer).map(drop)
}

/// The MCAP writer of a log, on any output.
type LogWriter<W> = mcap::Writer<mcap::write::NoSeek<std::io::BufWriter<W>>>;

/// Opens a log: the header, the scenario `metadata` when known up front,
/// the echo schema and channel. Returns the writer and the channel id.
fn start_log<W: Write>(
    w: W,
    metadata: Option<BTreeMap<String, String>>,
) -> Result<(LogWriter<W>, u16), EchoLogError> {
    let out = std::io::BufWriter::new(w);
    let options = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .library(format!("arcmap {}", crate::VERSION))
        .disable_seeking(true);
    let mut writer = options
        .create(mcap::write::NoSeek::new(out))
        .map_err(mcap_write_error)?;
    if let Some(metadata) = metadata {
        write_scenario(&mut writer, metadata)?;
    }
    let schema_id = writer
        .add_schema(ECHO_SCHEMA_NAME, "jsonschema", ECHO_SCHEMA.as_bytes())
        .map_err(mcap_write_error)?;
    let channel_id = writer
        .add_channel(schema_id, ECHO_TOPIC, "json", &BTreeMap::new())
        .map_err(mcap_write_error)?;
    Ok((writer, channel_id))
}

fn write_scenario<W: Write>(
    writer: &mut LogWriter<W>,
    metadata: BTreeMap<String, String>,
) -> Result<(), EchoLogError> {
    writer
        .write_metadata(&mcap::records::Metadata {
            name: SCENARIO_METADATA.to_string(),
            metadata,
        })
        .map_err(mcap_write_error)
}

/// One echo message; `buf` is reused between calls.
fn write_echo_message<W: Write>(
    writer: &mut LogWriter<W>,
    channel_id: u16,
    sequence: u32,
    e: &Echo,
    buf: &mut Vec<u8>,
) -> Result<(), EchoLogError> {
    buf.clear();
    serde_json::to_writer(&mut *buf, &EchoMessage::from_echo(e)).map_err(|err| {
        EchoLogError::Unwritable(format!("echo {sequence} does not serialise: {err}"))
    })?;
    // `as` saturates: negative times become 0 ns, the JSON keeps them.
    let ns = (e.time * 1e9).round() as u64;
    let header = mcap::records::MessageHeader {
        channel_id,
        sequence,
        log_time: ns,
        publish_time: ns,
    };
    writer
        .write_to_known_channel(&header, buf)
        .map_err(mcap_write_error)
}

/// Writes the summary and flushes; returns the output.
fn finish_log<W: Write>(mut writer: LogWriter<W>) -> Result<W, EchoLogError> {
    writer.finish().map_err(mcap_write_error)?;
    let mut out = writer.into_inner().into_inner();
    out.flush()?;
    out.into_inner()
        .map_err(|e| EchoLogError::Io(e.into_error()))
}

/// An echo log written as the echoes come, for a robot that logs while it
/// maps: [`EchoLogWriter::write`] appends one echo message at once (nothing
/// of the run is kept but the poses), [`EchoLogWriter::finish`] writes the
/// scenario and the summary.
///
/// Choice: the scenario record comes *after* the messages here, as its
/// poses and counts are known only at the end; [`read_echo_set`] accepts it
/// anywhere. The log is otherwise the format above, so `arcmap process`
/// and `inspect` read it as any other (only its bytes differ from
/// [`write_echo_set_stream`]'s for the same set).
///
/// ```
/// use arcmap_core::echolog::{read_echo_set, EchoLogWriter};
/// use arcmap_core::{Aabb, Echo, PairPose, Point2, PlannerKind, Scenario, SensorParams, World};
/// let world = World {
///     name: "robot".into(), bounds: Aabb::new((0.0, 0.0), (1.0, 1.0)),
///     segments: vec![], solids: vec![], scoring: arcmap_core::world::Scoring::None,
/// };
/// let scenario = Scenario {
///     world, planner: PlannerKind::Given, sensor: SensorParams::default(), seed: 0,
///     arcmap_version: arcmap_core::VERSION.into(), poses: vec![],
/// };
/// let mut log = EchoLogWriter::new(Vec::new(), scenario)?;
/// let at = Point2::new(0.5, 0.5);
/// log.add_pose(PairPose { id: 0, position: at, bearing: 0.0, time: 0.0 });
/// log.write(&Echo::monostatic(at, 0.0, 0.218, 0.4)?)?;
/// let bytes = log.finish()?;
/// assert_eq!(read_echo_set(&bytes[..])?.echoes.len(), 1);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct EchoLogWriter<W: Write> {
    writer: LogWriter<W>,
    channel_id: u16,
    scenario: Scenario,
    count: u32,
    buf: Vec<u8>,
}

impl<W: Write> EchoLogWriter<W> {
    /// Starts a log on `w` for `scenario` (its poses may be empty and grow
    /// with [`EchoLogWriter::add_pose`]).
    pub fn new(w: W, scenario: Scenario) -> Result<EchoLogWriter<W>, EchoLogError> {
        let (writer, channel_id) = start_log(w, None)?;
        Ok(EchoLogWriter {
            writer,
            channel_id,
            scenario,
            count: 0,
            buf: Vec::with_capacity(512),
        })
    }

    /// Records a pose of the pair (kept until [`EchoLogWriter::finish`]
    /// writes them with the scenario).
    pub fn add_pose(&mut self, pose: PairPose) {
        self.scenario.poses.push(pose);
    }

    /// Appends one echo. An invalid echo, or one of a pose not added, is an
    /// error and is not written; the log stays usable.
    pub fn write(&mut self, echo: &Echo) -> Result<(), EchoLogError> {
        let index = self.count;
        echo.validate()
            .map_err(|err| err.to_string())
            .and_then(|()| check_pair_id(echo, &self.scenario))
            .map_err(|reason| EchoLogError::Unwritable(format!("echo {index}: {reason}")))?;
        if index == u32::MAX {
            return Err(EchoLogError::Unwritable(
                "more echoes than the 32-bit message sequence holds".into(),
            ));
        }
        write_echo_message(
            &mut self.writer,
            self.channel_id,
            index,
            echo,
            &mut self.buf,
        )?;
        self.count += 1;
        Ok(())
    }

    /// Writes the scenario (with its poses and the echo count) and the
    /// summary; returns the output.
    pub fn finish(mut self) -> Result<W, EchoLogError> {
        let metadata = scenario_metadata(&self.scenario, self.count as usize)?;
        write_scenario(&mut self.writer, metadata)?;
        finish_log(self.writer)
    }
}

/// Writes `set` to a new file at `path` (replacing one that exists). For
/// outputs that must never be left half-written, write through a temporary
/// file and rename it (the CLI does).
pub fn write_echo_set_file(set: &EchoSet, path: impl AsRef<Path>) -> Result<(), EchoLogError> {
    let f = std::fs::File::create(path)?;
    write_echo_set(set, f)
}

/// What reading has found so far.
#[derive(Default)]
struct ReadState {
    metadata: Option<BTreeMap<String, String>>,
    /// Schema id -> encoding.
    schemas: BTreeMap<u16, String>,
    /// All channel ids seen, and which one is the echo channel.
    channels: BTreeMap<u16, String>,
    echo_channel: Option<u16>,
    echoes: Vec<Echo>,
    /// Echo messages read but not handed to a decoder yet (see
    /// [`read_echo_set`]).
    undecoded: MessageBlock,
    /// Echo messages handed to decoders so far.
    handed: usize,
    /// Blocks handed to the pool and not decoded yet.
    in_flight: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    /// Past the data section's end: the summary repeats schemas and
    /// channels, and holds no messages.
    in_summary: bool,
    /// The scenario's JSON, taken out of the metadata, until a task of
    /// the pool takes it to parse.
    scenario_json: Option<String>,
    /// The scenario, parsed on the pool while the echoes are read (at 10^6
    /// echoes its poses are some 35 MB of JSON, 70 ms of the reading
    /// thread's time); `None` before the metadata or without the key.
    scenario: Option<ParsedScenario>,
}

/// Where a task of the pool leaves the parsed scenario (or why it does not
/// parse).
type ParsedScenario = std::sync::Arc<std::sync::OnceLock<Result<Scenario, String>>>;

/// Echo messages decoded together: large enough for two to many threads,
/// small enough to hold little (some 1.6 MB of JSON).
const DECODE_BLOCK: usize = 4096;

/// Most bytes a new [`MessageBlock`] reserves: twice a block of the
/// echo messages arcmap writes.
const BLOCK_ROOM: usize = 4 << 20;

/// Messages end to end in one buffer: one copy each from the file's
/// buffer, no allocation per message (a million of them, freed on another
/// thread, were a tenth of the reading thread's time).
#[derive(Debug, Default)]
struct MessageBlock {
    bytes: Vec<u8>,
    /// Where each message ends in `bytes`.
    ends: Vec<usize>,
}

impl MessageBlock {
    fn len(&self) -> usize {
        self.ends.len()
    }

    fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }

    fn push(&mut self, message: &[u8]) {
        self.bytes.extend_from_slice(message);
        self.ends.push(self.bytes.len());
    }

    /// The messages in order.
    fn iter(&self) -> impl Iterator<Item = &[u8]> {
        let starts = std::iter::once(0).chain(self.ends.iter().copied());
        starts.zip(&self.ends).map(|(a, &b)| &self.bytes[a..b])
    }

    /// The block, leaving an empty one with room for as many bytes (up to
    /// [`BLOCK_ROOM`]: one huge message must not make every block huge).
    fn take(&mut self) -> MessageBlock {
        let room = MessageBlock {
            bytes: Vec::with_capacity(self.bytes.len().min(BLOCK_ROOM)),
            ends: Vec::with_capacity(self.ends.len()),
        };
        std::mem::replace(self, room)
    }
}

/// One echo message: decoded and checked; `index` is its place in the log.
fn decode_echo(index: usize, data: &[u8]) -> Result<Echo, EchoLogError> {
    let msg = match decode_as_written(data) {
        Some(msg) => msg,
        None => serde_json::from_slice(data).map_err(|e| EchoLogError::InvalidEcho {
            index,
            reason: format!("not a valid echo message: {e}"),
        })?,
    };
    let echo = msg.into_echo();
    echo.validate().map_err(|err| EchoLogError::InvalidEcho {
        index,
        reason: err.to_string(),
    })?;
    Ok(echo)
}

/// An echo message laid out byte for byte as arcmap writes it (serde's
/// field order, no spaces, every float with a fraction or an exponent),
/// decoded without serde; `None` for anything else, which serde_json then
/// decodes (or refuses) as before. Half of a large log's reading was
/// serde's general JSON machinery. Numbers are checked against JSON's
/// grammar and read exactly (Clinger's fast path, see [`POW10`], or
/// `f64::from_str`), correctly rounded as serde_json's `float_roundtrip`
/// parser reads them: the same bits. Integer tokens in float fields
/// (which serde reads through its integer path) and out-of-range values
/// are left to serde.
fn decode_as_written(data: &[u8]) -> Option<EchoMessage> {
    // Checked once here rather than token by token: a message this reader
    // takes is ASCII throughout (each byte is matched), so one that is not
    // UTF-8 goes to serde either way.
    let text = std::str::from_utf8(data).ok()?;
    let mut at = Cursor { text, pos: 0 };
    let time = at.value(b"{\"time\":")?.float()?;
    let pair_id = at.value(b",\"pair_id\":")?.integer()?;
    let firing = match at.value(b",\"firing\":\"")?.take(3)? {
        b"aa\"" => Firing::Aa,
        b"ab\"" => Firing::Ab,
        b"ba\"" => Firing::Ba,
        b"bb\"" => Firing::Bb,
        _ => return None,
    };
    let transmitter = at.value(b",\"transmitter\":")?.pair()?;
    let receiver = at.value(b",\"receiver\":")?.pair()?;
    let pair_position = at.value(b",\"pair_position\":")?.pair()?;
    let bearing = at.value(b",\"bearing\":")?.float()?;
    let half_beamwidth = at.value(b",\"half_beamwidth\":")?.float()?;
    let path_length = at.value(b",\"path_length\":")?.float()?;
    if let Some(range) = at.value(b",\"range\":") {
        // Informative: read by no one, but it must be a number.
        range.float()?;
    }
    at.literal(b"}")?;
    (at.pos == data.len()).then_some(EchoMessage {
        time,
        pair_id,
        firing,
        transmitter,
        receiver,
        pair_position,
        bearing,
        half_beamwidth,
        path_length,
        range: 0.0,
    })
}

/// Exact powers of ten, for Clinger's fast path in [`Cursor::float`]: a
/// decimal whose digits, read as one integer, are below 2^53 and whose
/// fraction has at most 22 digits is that integer over a power of ten,
/// both exact `f64`s, so their quotient, rounded once by the division, is
/// the correctly rounded value of the decimal (the first step of every
/// correct parser, `f64::from_str`'s included).
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// A position in a message being read by [`decode_as_written`].
struct Cursor<'a> {
    text: &'a str,
    pos: usize,
}

/// The value of eight ASCII digits, first digit in the lowest byte (a
/// little-endian load), or `None` if any of the eight is not a digit: three
/// multiplications for the eight (Lemire's SWAR parsing, as in simdjson
/// and fast_float).
#[inline(always)]
fn eight_digits(chunk: u64) -> Option<u64> {
    // A byte is a digit iff its high nibble is 3 and adding 6 leaves it so.
    let high = chunk & 0xF0F0_F0F0_F0F0_F0F0;
    let carry = (chunk.wrapping_add(0x0606_0606_0606_0606) & 0xF0F0_F0F0_F0F0_F0F0) >> 4;
    if high | carry != 0x3333_3333_3333_3333 {
        return None;
    }
    let v = chunk - 0x3030_3030_3030_3030;
    // Pairs, then quadruples, then the eight.
    let v = v.wrapping_mul(10).wrapping_add(v >> 8);
    let lo = (v & 0x0000_00FF_0000_00FF).wrapping_mul(100 + (1_000_000 << 32));
    let hi = ((v >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32));
    Some(lo.wrapping_add(hi) >> 32)
}

impl<'a> Cursor<'a> {
    /// The message's bytes.
    fn data(&self) -> &'a [u8] {
        self.text.as_bytes()
    }

    /// The next `n` bytes.
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let out = self.data().get(self.pos..self.pos + n)?;
        self.pos += n;
        Some(out)
    }

    /// Steps over `key` (what precedes a value), if it comes next (else
    /// stays), to read the value.
    fn value(&mut self, key: &[u8]) -> Option<&mut Self> {
        self.literal(key)?;
        Some(self)
    }

    /// Steps over `expected`, if it comes next (else stays).
    fn literal(&mut self, expected: &[u8]) -> Option<()> {
        let next = self.data().get(self.pos..self.pos + expected.len())?;
        if next != expected {
            return None;
        }
        self.pos += expected.len();
        Some(())
    }

    /// The number of digits from the current position.
    fn digits(&self) -> usize {
        self.data()[self.pos..]
            .iter()
            .take_while(|b| b.is_ascii_digit())
            .count()
    }

    /// A JSON integer without sign or leading zeros, as a `u32`.
    fn integer(&mut self) -> Option<u32> {
        let (start, n) = (self.pos, self.digits());
        let token = self.take(n)?;
        if n == 0 || (n > 1 && token[0] == b'0') {
            return None;
        }
        self.text.get(start..self.pos)?.parse().ok()
    }

    /// Steps over the digits from the current position, adding them to
    /// `mantissa` (kept while it stays below 2^53; see `POW10`, and
    /// `exact`, which turns false for good once it does not); returns
    /// their number. Eight at a time where eight follow.
    #[inline(always)]
    fn mantissa_digits(&mut self, mantissa: &mut u64, exact: &mut bool) -> usize {
        let data = self.data();
        let from = self.pos;
        while let Some(&chunk) = data.get(self.pos..).and_then(<[u8]>::first_chunk::<8>) {
            let Some(value) = eight_digits(u64::from_le_bytes(chunk)) else {
                break;
            };
            // Exact after the eight iff the whole run so far is below 2^53
            // (its prefixes are smaller); 2^53 * 10^8 may overflow.
            match mantissa
                .checked_mul(100_000_000)
                .and_then(|m| m.checked_add(value))
            {
                Some(m) if m < 1 << 53 && *exact => *mantissa = m,
                _ => {
                    *exact = false;
                    *mantissa = 0;
                }
            }
            self.pos += 8;
        }
        while let Some(&b) = data.get(self.pos).filter(|b| b.is_ascii_digit()) {
            *mantissa = *mantissa * 10 + u64::from(b - b'0');
            *exact &= *mantissa < 1 << 53;
            if !*exact {
                *mantissa = 0; // no longer used; kept from overflowing
            }
            self.pos += 1;
        }
        self.pos - from
    }

    /// A JSON number with a fraction or an exponent, finite as an `f64`.
    fn float(&mut self) -> Option<f64> {
        let start = self.pos;
        let negative = self.data().get(self.pos) == Some(&b'-');
        self.pos += usize::from(negative);
        // The digits as one integer, while it stays below 2^53 (see
        // `POW10`), in the same pass as the grammar check.
        let mut mantissa = 0u64;
        let mut exact = true;
        let int = self.mantissa_digits(&mut mantissa, &mut exact);
        if int == 0 || (int > 1 && self.data()[start + usize::from(negative)] == b'0') {
            return None;
        }
        let mut fraction = None;
        if self.data().get(self.pos) == Some(&b'.') {
            self.pos += 1;
            let frac = self.mantissa_digits(&mut mantissa, &mut exact);
            if frac == 0 {
                return None;
            }
            fraction = Some(frac);
        }
        let mut exponent = false;
        if matches!(self.data().get(self.pos), Some(b'e' | b'E')) {
            self.pos += 1;
            if matches!(self.data().get(self.pos), Some(b'+' | b'-')) {
                self.pos += 1;
            }
            let n = self.digits();
            if n == 0 {
                return None;
            }
            self.pos += n;
            exponent = true;
        }
        match (fraction, exponent) {
            (None, false) => return None,
            (Some(frac), false) if exact && frac < POW10.len() => {
                // Clinger's fast path: see `POW10`.
                let value = mantissa as f64 / POW10[frac];
                return Some(if negative { -value } else { value });
            }
            _ => {}
        }
        let value: f64 = self.text.get(start..self.pos)?.parse().ok()?;
        value.is_finite().then_some(value)
    }

    /// `[x,y]`, two floats.
    fn pair(&mut self) -> Option<[f64; 2]> {
        self.literal(b"[")?;
        let x = self.float()?;
        self.literal(b",")?;
        let y = self.float()?;
        self.literal(b"]")?;
        Some([x, y])
    }
}

/// Echo messages decoded, a block at a time: `(index of the block's first
/// message, its echoes or its first invalid message's error)`.
type DecodedBlocks = std::sync::Mutex<Vec<(usize, Result<Vec<Echo>, EchoLogError>)>>;

impl ReadState {
    /// Hands the messages held back to a decoder of `scope`, which adds
    /// them to `decoded`: the next records are read meanwhile.
    fn hand_off<'s>(&mut self, scope: &rayon::Scope<'s>, decoded: &'s DecodedBlocks) {
        if self.undecoded.is_empty() {
            return;
        }
        use std::sync::atomic::Ordering::{AcqRel, Acquire};
        let block = self.undecoded.take();
        let base = self.handed;
        self.handed += block.len();
        let decode = move || {
            let echoes = block
                .iter()
                .enumerate()
                .map(|(k, data)| decode_echo(base + k, data))
                .collect();
            let mut blocks = decoded
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            blocks.push((base, echoes));
        };
        // Reading outpaces decoding: past two blocks a thread in flight,
        // the reading thread decodes this one itself, so that the blocks
        // held stay few (a pool of one thread decodes them all so).
        let threads = rayon::current_num_threads();
        if threads > 1 && self.in_flight.load(Acquire) < 2 * threads {
            self.in_flight.fetch_add(1, AcqRel);
            let in_flight = std::sync::Arc::clone(&self.in_flight);
            scope.spawn(move |_| {
                decode();
                in_flight.fetch_sub(1, AcqRel);
            });
        } else {
            decode();
        }
    }

    /// The record's effect; a block of messages is handed to a decoder once
    /// it is full.
    fn on_record<'s>(
        &mut self,
        record: mcap::records::Record<'_>,
        scope: &rayon::Scope<'s>,
        decoded: &'s DecodedBlocks,
    ) -> Result<(), EchoLogError> {
        let result = self.on_structure(record);
        if let Some(json) = self.scenario_json.take() {
            let parsed = ParsedScenario::default();
            let slot = std::sync::Arc::clone(&parsed);
            scope.spawn(move |_| {
                let _ = slot.set(serde_json::from_str(&json).map_err(|e| e.to_string()));
            });
            self.scenario = Some(parsed);
        }
        if self.undecoded.len() >= DECODE_BLOCK {
            self.hand_off(scope, decoded);
        }
        result
    }

    fn on_structure(&mut self, record: mcap::records::Record<'_>) -> Result<(), EchoLogError> {
        use mcap::records::Record;
        match record {
            Record::Metadata(m) if m.name == SCENARIO_METADATA => {
                if self.metadata.is_some() {
                    return Err(EchoLogError::InvalidScenario(format!(
                        "more than one '{SCENARIO_METADATA}' metadata record"
                    )));
                }
                check_format_version(&m.metadata)?;
                let mut metadata = m.metadata;
                self.scenario_json = metadata.remove("scenario");
                self.metadata = Some(metadata);
            }
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.encoding);
            }
            Record::DataEnd(_) => self.in_summary = true,
            Record::Channel(c) => {
                // The summary repeats channels; one id with two topics is
                // two readings of one file.
                if let Some(topic) = self.channels.get(&c.id) {
                    if *topic != c.topic {
                        return Err(EchoLogError::Corrupt(format!(
                            "channel {} is defined as '{topic}' and again as '{}'",
                            c.id, c.topic
                        )));
                    }
                }
                if c.topic == ECHO_TOPIC {
                    if c.message_encoding != "json" {
                        return Err(EchoLogError::NotAnEchoLog(format!(
                            "channel {ECHO_TOPIC} has message encoding '{}', not 'json'",
                            c.message_encoding
                        )));
                    }
                    match self.echo_channel {
                        Some(id) if id != c.id => {
                            return Err(EchoLogError::NotAnEchoLog(format!(
                                "more than one {ECHO_TOPIC} channel"
                            )));
                        }
                        _ => self.echo_channel = Some(c.id),
                    }
                }
                self.channels.insert(c.id, c.topic);
            }
            Record::Message { header, .. } if self.in_summary => {
                return Err(EchoLogError::Corrupt(format!(
                    "message {} lies in the summary section, after the data end",
                    header.sequence
                )));
            }
            Record::Message { header, data } => {
                if !self.channels.contains_key(&header.channel_id) {
                    return Err(EchoLogError::Corrupt(format!(
                        "message {} refers to channel {} before it is defined",
                        header.sequence, header.channel_id
                    )));
                }
                if Some(header.channel_id) == self.echo_channel {
                    self.undecoded.push(&data);
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn finish(self) -> Result<EchoSet, EchoLogError> {
        let Some(echo_channel) = self.echo_channel else {
            return Err(EchoLogError::NotAnEchoLog(format!(
                "no {ECHO_TOPIC} channel"
            )));
        };
        let Some(metadata) = self.metadata else {
            return Err(EchoLogError::NotAnEchoLog(format!(
                "no '{SCENARIO_METADATA}' metadata record"
            )));
        };
        let _ = echo_channel;
        let parsed = self.scenario.ok_or_else(|| {
            EchoLogError::InvalidScenario("the metadata has no 'scenario' key".into())
        })?;
        // The reading's scope has ended, so the task has left its result
        // (and dropped its handle).
        let parsed = std::sync::Arc::try_unwrap(parsed)
            .ok()
            .and_then(std::sync::OnceLock::into_inner)
            .ok_or_else(|| EchoLogError::InvalidScenario("the scenario was not parsed".into()))?;
        let scenario = parsed.map_err(|e| {
            EchoLogError::InvalidScenario(format!("'scenario' does not parse: {e}"))
        })?;
        scenario
            .world
            .validate()
            .map_err(|why| EchoLogError::InvalidScenario(format!("world: {why}")))?;
        // The readable keys repeat the scenario; a log where they disagree
        // has been edited or damaged, and a reader could show either.
        let agree = [
            ("world", scenario.world.name.clone()),
            ("planner", scenario.planner.short_name().to_string()),
            ("seed", scenario.seed.to_string()),
            ("pose_count", scenario.poses.len().to_string()),
            ("sensor_model", scenario.sensor.model.name().to_string()),
        ];
        for (key, value) in agree {
            if let Some(found) = metadata.get(key) {
                if *found != value {
                    return Err(EchoLogError::InvalidScenario(format!(
                        "the metadata's {key} '{found}' disagrees with the scenario's '{value}'"
                    )));
                }
            }
        }
        if let Some(count) = metadata.get("echo_count") {
            if count.parse::<usize>().ok() != Some(self.echoes.len()) {
                return Err(EchoLogError::Corrupt(format!(
                    "the scenario announces {count} echoes, the log holds {}",
                    self.echoes.len()
                )));
            }
        }
        for (index, e) in self.echoes.iter().enumerate() {
            check_pair_id(e, &scenario)
                .map_err(|reason| EchoLogError::InvalidEcho { index, reason })?;
        }
        Ok(EchoSet {
            scenario,
            echoes: self.echoes,
        })
    }
}

/// An echo must name a pose of its scenario (a scenario without poses, e.g.
/// echoes from a robot that did not record them, accepts any `pair_id`).
fn check_pair_id(e: &Echo, scenario: &Scenario) -> Result<(), String> {
    let n = scenario.poses.len();
    if n > 0 && e.pair_id as usize >= n {
        return Err(format!(
            "pair_id {} is not a pose of the scenario ({n} poses)",
            e.pair_id
        ));
    }
    Ok(())
}

fn check_format_version(m: &BTreeMap<String, String>) -> Result<(), EchoLogError> {
    match m.get("format_version") {
        None => Err(EchoLogError::InvalidScenario(
            "the metadata has no 'format_version' key".into(),
        )),
        Some(v) if v.trim() == FORMAT_VERSION.to_string() => Ok(()),
        Some(v) => Err(EchoLogError::UnsupportedVersion {
            found: v.clone(),
            supported: FORMAT_VERSION,
        }),
    }
}

/// Longest single record the reader accepts (a log of a room is well under
/// a megabyte; this only guards against absurd lengths in corrupt files).
const RECORD_LENGTH_LIMIT: usize = 1 << 30;
/// Bytes asked of the input per read: the reader's requests are only hints,
/// and a corrupt length must not turn into a huge allocation.
const READ_PIECE: usize = 1 << 16;

/// Turns a reader error into ours; `head` is the first bytes of the input
/// (up to the magic's length), `total` the bytes read so far.
fn mcap_read_error(e: mcap::McapError, head: &[u8], total: u64) -> EchoLogError {
    use mcap::McapError as M;
    let bad_magic = || EchoLogError::NotMcap("its first bytes are not the MCAP magic".into());
    match e {
        M::BadMagic => bad_magic(),
        M::UnexpectedEof if total == 0 => EchoLogError::NotMcap("the input is empty".into()),
        M::UnexpectedEof if total < mcap::MAGIC.len() as u64 => {
            if mcap::MAGIC.starts_with(head) {
                EchoLogError::NotMcap(format!("the input is only {total} bytes long"))
            } else {
                bad_magic()
            }
        }
        M::UnexpectedEof => EchoLogError::Corrupt(format!(
            "it ends in the middle of a record after {total} bytes"
        )),
        M::Io(io) => EchoLogError::Io(io),
        other => EchoLogError::Corrupt(other.to_string()),
    }
}

/// Reads an echo log from `r` to its end (a file, `stdin`, a byte slice).
///
/// Refuses, with a typed error: input that is not MCAP, a truncated or
/// corrupt file (failed CRC, missing end), an MCAP without the echo channel
/// or the scenario metadata, an unsupported format version, and any echo
/// that fails [`Echo::validate`] (naming its index).
///
/// The echo messages are decoded by blocks of 4,096 on the
/// pool's threads while the reading goes on (with a pool of one thread, or
/// when two blocks a thread wait already, by the reading thread, a block
/// at a time). Errors are those of a reader that decodes each message on
/// arrival: the first invalid message in log order, else the first damage
/// of the file.
pub fn read_echo_set<R: Read>(r: R) -> Result<EchoSet, EchoLogError> {
    let mut state = ReadState::default();
    let decoded = DecodedBlocks::default();
    // In place: the reading stays on this thread (`r` need not be `Send`).
    let read = rayon::in_place_scope(|scope| {
        let read = read_mcap_records(
            r,
            true,
            None,
            |record| state.on_record(record, scope, &decoded),
            |e, seen| match e {
                // arcmap writes no compressed chunks: such an MCAP is another
                // kind (a ROS 2 bag, say), not a damaged log.
                mcap::McapError::UnsupportedCompression(c) => EchoLogError::NotAnEchoLog(format!(
                    "its chunks are {c}-compressed, and echo logs are not"
                )),
                e => mcap_read_error(e, &seen.head, seen.total),
            },
        );
        state.hand_off(scope, &decoded);
        read
    });
    let mut blocks = decoded
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    blocks.sort_unstable_by_key(|&(base, _)| base);
    state.echoes.reserve_exact(state.handed);
    for (_, block) in blocks {
        // An invalid echo before the damage is what a reader met first.
        state.echoes.extend(block?);
    }
    read?;
    state.finish()
}

/// How much of an input a read has seen, for errors that tell a foreign or
/// short input from a damaged one.
#[derive(Debug, Default)]
pub struct ReadSoFar {
    /// Bytes read.
    pub total: u64,
    /// The first bytes (up to the MCAP magic's length).
    pub head: Vec<u8>,
}

/// Reads the MCAP `r` to its end and calls `each` with every record of the
/// kinds arcmap uses (schemas, channels, messages, metadata, the data end),
/// those in chunks included (unpacked and checked by arcmap, not by the
/// `mcap` crate, whose chunk reader hangs or panics on some damaged
/// chunks); compressed chunks need `decompress`. The first error of the stream, of a record or of `r`
/// (as [`mcap::McapError::Io`]) goes to `error` with what had been read,
/// and ends the read. With `strict_end`, bytes after the end magic are an
/// error. Shared by the echo-log reader and the ROS 2 import.
pub fn read_mcap_records<R: Read, E>(
    mut r: R,
    strict_end: bool,
    decompress: Option<Decompress>,
    mut each: impl FnMut(mcap::records::Record<'_>) -> Result<(), E>,
    error: impl Fn(mcap::McapError, &ReadSoFar) -> E,
) -> Result<(), E> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_check_finishes_after_end_magic(strict_end)
            .with_record_length_limit(RECORD_LENGTH_LIMIT)
            // Chunks are unpacked by `for_each_record`, which checks them
            // before the `mcap` crate's chunk reader sees them.
            .with_emit_chunks(true),
    );
    let mut seen = ReadSoFar {
        total: 0,
        head: Vec::with_capacity(mcap::MAGIC.len()),
    };
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| error(e, &seen))? {
            LinearReadEvent::ReadRequest(need) => {
                let piece = reader.insert(need.clamp(1, READ_PIECE));
                let n = loop {
                    match r.read(piece) {
                        Ok(n) => break n,
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                        Err(e) => return Err(error(mcap::McapError::Io(e), &seen)),
                    }
                };
                let keep = (mcap::MAGIC.len() - seen.head.len()).min(n);
                seen.head.extend_from_slice(&piece[..keep]);
                seen.total += n as u64;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { data, opcode } => {
                for_each_record(opcode, data, decompress, &mut |record| match record {
                    Ok(record) => each(record),
                    Err(e) => Err(error(e, &seen)),
                })?;
            }
        }
    }
    Ok(())
}

/// The opcodes an arcmap reader looks at; the others are not parsed at all.
const USED_OPCODES: [u8; 6] = [
    mcap::records::op::DATA_END,
    mcap::records::op::SCHEMA,
    mcap::records::op::CHANNEL,
    mcap::records::op::MESSAGE,
    mcap::records::op::METADATA,
    mcap::records::op::CHUNK,
];

/// Decompresses a chunk's records: `(compression, data, uncompressed_size)`
/// to at most `uncompressed_size + 1` bytes (so that a longer stream shows),
/// or an error.
pub type Decompress = fn(&str, &[u8], usize) -> Result<Vec<u8>, mcap::McapError>;

/// A record parsed from a file's buffer (or a chunk's), borrowing it.
type ParsedRecord<'r> = Result<mcap::records::Record<'r>, mcap::McapError>;

/// Calls `each` with the record `opcode`/`data` of a [`mcap::sans_io::LinearReader`]
/// with [`emit_chunks`](mcap::sans_io::LinearReaderOptions::with_emit_chunks)
/// on (for a chunk, its records one by one), or with the error that stops
/// reading. Records of other kinds than schemas, channels, messages and
/// metadata are skipped unparsed. Compressed chunks need `decompress`;
/// without it they are an error (arcmap's logs are uncompressed; the ROS 2
/// import passes zstd and lz4).
///
/// Chunks are unpacked here, not by the `mcap` crate (0.24 to 0.26), whose
/// chunk reader hangs or panics on some damaged chunks: it loops for ever
/// when the compressed data ends before the announced uncompressed size (a
/// zstd chunk of 0 bytes announcing 4,326, found by the `ros2_import` fuzz
/// target), and it subtracts an uncompressed record's length from the
/// chunk's rest unchecked (an overflow, found by the mutation corpus).
/// Here the decompressed size must be the announced one, the CRC must
/// match (when not 0), and every record must end inside its chunk. And
/// records arcmap does not use are never parsed (an attachment shorter than
/// its header makes `parse_record` slice backwards).
fn for_each_record<E>(
    opcode: u8,
    data: &[u8],
    decompress: Option<Decompress>,
    each: &mut dyn FnMut(ParsedRecord<'_>) -> Result<(), E>,
) -> Result<(), E> {
    use mcap::records::op;
    if opcode != op::CHUNK {
        if USED_OPCODES.contains(&opcode) {
            return each(mcap::parse_record(opcode, data));
        }
        return Ok(());
    }
    let records = match unpack_chunk(data, decompress) {
        Ok(r) => r,
        Err(e) => return each(Err(e)),
    };
    let mut rest = &records[..];
    while !rest.is_empty() {
        let (opcode, body, after) = match split_record(rest) {
            Ok(r) => r,
            Err(e) => return each(Err(e)),
        };
        if USED_OPCODES.contains(&opcode) && opcode != op::CHUNK {
            each(mcap::parse_record(opcode, body))?;
        }
        rest = after;
    }
    Ok(())
}

/// A chunk's records, decompressed and CRC checked.
fn unpack_chunk(
    body: &[u8],
    decompress: Option<Decompress>,
) -> Result<std::borrow::Cow<'_, [u8]>, mcap::McapError> {
    use mcap::McapError as M;
    // The chunk's header parses safely (its data length is checked).
    let mcap::records::Record::Chunk { header, data } =
        mcap::parse_record(mcap::records::op::CHUNK, body)?
    else {
        return Err(M::UnexpectedEoc);
    };
    let records = if header.compression.is_empty() {
        // Stored as is: the announced size is the data's (a chunk claiming
        // 0 or 2^62 bytes of records has been damaged or forged).
        if header.uncompressed_size != data.len() as u64 {
            return Err(M::BadChunkLength {
                header: header.uncompressed_size,
                available: data.len() as u64,
            });
        }
        data
    } else {
        let size = usize::try_from(header.uncompressed_size)
            .ok()
            // The memory budget (`--max-memory`) bounds it too: the size is
            // a number from the file.
            .filter(|&n| {
                n <= RECORD_LENGTH_LIMIT
                    && n as u64 <= crate::budget::MemoryBudget::current().bytes()
            })
            .ok_or(M::ChunkTooLarge(header.uncompressed_size))?;
        let unpack =
            decompress.ok_or_else(|| M::UnsupportedCompression(header.compression.clone()))?;
        let out = unpack(&header.compression, &data, size)?;
        if out.len() != size {
            return Err(M::BadChunkLength {
                header: header.uncompressed_size,
                available: out.len() as u64,
            });
        }
        std::borrow::Cow::Owned(out)
    };
    // crc32fast (already in the tree through mcap and png): the byte-wise
    // table was a tenth of `process`'s time on a 300 MB log.
    let calculated = crc32fast::hash(&records);
    if header.uncompressed_crc != 0 && header.uncompressed_crc != calculated {
        return Err(M::BadChunkCrc {
            saved: header.uncompressed_crc,
            calculated,
        });
    }
    Ok(records)
}

/// The first record of `data` (opcode, u64 length, body): its opcode, its
/// body and what follows; an error if it does not end inside `data`.
fn split_record(data: &[u8]) -> Result<(u8, &[u8], &[u8]), mcap::McapError> {
    const OPCODE_LEN: usize = 9;
    let len = data
        .get(1..OPCODE_LEN)
        .and_then(|raw| raw.try_into().ok())
        .map(u64::from_le_bytes)
        .ok_or(mcap::McapError::UnexpectedEoc)?;
    let rest = &data[OPCODE_LEN..];
    if len > rest.len() as u64 {
        return Err(mcap::McapError::UnexpectedEoc);
    }
    let (body, after) = rest.split_at(len as usize);
    Ok((data[0], body, after))
}

/// Reads the echo log at `path`.
pub fn read_echo_set_file(path: impl AsRef<Path>) -> Result<EchoSet, EchoLogError> {
    let f = std::fs::File::open(path)?;
    read_echo_set(std::io::BufReader::new(f))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo::PairPose;
    use crate::geometry::{Aabb, Segment};
    use crate::scenario::PlannerKind;
    use crate::sensor::SensorParams;
    use crate::world::{Scoring, World};

    /// A hand-made set: a square room, four poses, a few echoes of every
    /// firing kind with awkward floats.
    fn sample_set() -> EchoSet {
        let world = World {
            name: "square".into(),
            bounds: Aabb::new((0.0, 0.0), (2.0, 2.0)),
            segments: vec![
                Segment::new((0.0, 0.0), (2.0, 0.0)),
                Segment::new((2.0, 0.0), (2.0, 2.0)),
                Segment::new((2.0, 2.0), (0.0, 2.0)),
                Segment::new((0.0, 2.0), (0.0, 0.0)),
            ],
            solids: vec![],
            scoring: Scoring::None,
        };
        let sensor = SensorParams::default();
        let poses: Vec<PairPose> = (0..4)
            .map(|i| PairPose {
                id: i,
                position: Point2::new(0.5 + 0.1 * i as f64, 1.0 / 3.0),
                bearing: std::f64::consts::PI / 7.0 * i as f64,
                time: 0.2 * i as f64,
            })
            .collect();
        let mut echoes = Vec::new();
        for p in &poses {
            for (k, f) in Firing::ALL.iter().enumerate() {
                if (p.id as usize + k) % 5 == 4 {
                    continue; // a missed firing
                }
                let a = Point2::new(p.position.x - 0.045, p.position.y);
                let b = Point2::new(p.position.x + 0.045, p.position.y);
                let (t, r) = match f {
                    Firing::Aa => (a, a),
                    Firing::Ab => (a, b),
                    Firing::Ba => (b, a),
                    Firing::Bb => (b, b),
                };
                echoes.push(Echo {
                    time: p.time + 0.05 * k as f64,
                    pair_id: p.id,
                    firing: *f,
                    transmitter: t,
                    receiver: r,
                    pair_position: p.position,
                    bearing: p.bearing,
                    half_beamwidth: sensor.half_beamwidth,
                    path_length: 0.1 + 1.0 / (3.0 + k as f64) + 1e-17 * p.id as f64,
                });
            }
        }
        EchoSet {
            scenario: Scenario {
                world,
                planner: PlannerKind::AngularScanner {
                    centre: Point2::new(1.0, 1.0),
                },
                sensor,
                seed: 42,
                arcmap_version: crate::VERSION.to_string(),
                poses,
            },
            echoes,
        }
    }

    fn to_bytes(set: &EchoSet) -> Vec<u8> {
        let mut v = Vec::new();
        write_echo_set_stream(set, &mut v).unwrap();
        v
    }

    #[test]
    fn a_log_written_echo_by_echo_reads_back_as_the_set() {
        let set = sample_set();
        let mut scenario = set.scenario.clone();
        let poses = std::mem::take(&mut scenario.poses);
        let mut log = EchoLogWriter::new(Vec::new(), scenario).unwrap();
        for pose in &poses {
            log.add_pose(*pose);
        }
        let mut bad = set.echoes[0];
        bad.path_length = -1.0;
        for (k, e) in set.echoes.iter().enumerate() {
            if k == 1 {
                // Refused, and the log goes on.
                assert!(matches!(log.write(&bad), Err(EchoLogError::Unwritable(_))));
            }
            log.write(e).unwrap();
        }
        let bytes = log.finish().unwrap();
        assert_eq!(read_echo_set(&bytes[..]).unwrap(), set);
    }

    #[test]
    fn stream_roundtrip_is_exact() {
        let set = sample_set();
        let bytes = to_bytes(&set);
        assert_eq!(&bytes[..8], mcap::MAGIC);
        let back = read_echo_set(&bytes[..]).unwrap();
        assert_eq!(back, set);
        assert_eq!(back.missed_firings(), set.missed_firings());
    }

    #[test]
    fn file_roundtrip_and_file_equals_stream() {
        let set = sample_set();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.mcap");
        write_echo_set_file(&set, &path).unwrap();
        assert_eq!(read_echo_set_file(&path).unwrap(), set);
        assert_eq!(std::fs::read(&path).unwrap(), to_bytes(&set));
        // A seekable writer that is not a file gives the same bytes too.
        let mut cur = std::io::Cursor::new(Vec::new());
        write_echo_set(&set, &mut cur).unwrap();
        assert_eq!(cur.into_inner(), to_bytes(&set));
    }

    #[test]
    fn same_set_gives_identical_bytes() {
        let set = sample_set();
        assert_eq!(to_bytes(&set), to_bytes(&set.clone()));
    }

    #[test]
    fn empty_set_roundtrips() {
        let mut set = sample_set();
        set.echoes.clear();
        assert_eq!(read_echo_set(&to_bytes(&set)[..]).unwrap(), set);
    }

    #[test]
    fn messages_carry_sequence_time_and_schema() {
        let set = sample_set();
        let bytes = to_bytes(&set);
        let mut seen = 0;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            assert_eq!(m.channel.topic, ECHO_TOPIC);
            assert_eq!(m.channel.message_encoding, "json");
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "jsonschema");
            let _: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            let e = &set.echoes[m.sequence as usize];
            assert_eq!(m.sequence as usize, seen);
            assert_eq!(m.log_time, (e.time * 1e9).round() as u64);
            assert_eq!(m.publish_time, m.log_time);
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(v["firing"], e.firing.as_str());
            assert_eq!(v["range"].as_f64().unwrap(), e.range());
            seen += 1;
        }
        assert_eq!(seen, set.echoes.len());
    }

    #[test]
    fn truncated_log_is_an_error_at_every_offset() {
        let bytes = to_bytes(&sample_set());
        for len in 0..bytes.len() {
            match read_echo_set(&bytes[..len]) {
                Err(EchoLogError::NotMcap(_)) => assert!(len < 8, "len {len}"),
                Err(EchoLogError::Corrupt(_)) => {}
                other => panic!("truncated at {len}: expected an error, got {other:?}"),
            }
        }
    }

    #[test]
    fn flipped_bytes_never_panic_and_data_flips_are_caught() {
        let set = sample_set();
        let bytes = to_bytes(&set);
        for i in (0..bytes.len()).step_by(7) {
            let mut b = bytes.clone();
            b[i] ^= 0x5a;
            // Every byte is covered by a CRC, the magic or a length; reading
            // must fail (or, for bytes CRCs do not cover, give the same set).
            match read_echo_set(&b[..]) {
                Err(_) => {}
                Ok(back) => assert_eq!(back, set, "flip at {i} changed the set silently"),
            }
        }
    }

    #[test]
    fn foreign_bytes_are_not_mcap() {
        let e = read_echo_set(&b"P1\n2 2\n0101 this is not an MCAP file"[..]).unwrap_err();
        assert!(matches!(e, EchoLogError::NotMcap(_)), "{e}");
        assert!(e.to_string().starts_with("not an MCAP file"), "{e}");
        let e = read_echo_set(&b""[..]).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let e = read_echo_set(&b"hello\n"[..]).unwrap_err();
        assert!(e.to_string().contains("not the MCAP magic"), "{e}");
        let e = read_echo_set(&mcap::MAGIC[..5]).unwrap_err();
        assert!(e.to_string().contains("only 5 bytes"), "{e}");
    }

    /// An MCAP with messages on another topic and no arcmap metadata.
    #[test]
    fn mcap_with_another_topic_is_refused() {
        let mut out = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::WriteOptions::new()
                .compression(None)
                .create(&mut out)
                .unwrap();
            let ch = w
                .add_channel(0, "/chatter", "json", &BTreeMap::new())
                .unwrap();
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: 0,
                    log_time: 0,
                    publish_time: 0,
                },
                b"{\"data\": \"hello\"}",
            )
            .unwrap();
            w.finish().unwrap();
        }
        let e = read_echo_set(&out.into_inner()[..]).unwrap_err();
        assert!(matches!(e, EchoLogError::NotAnEchoLog(_)), "{e}");
        assert!(
            e.to_string().contains("an MCAP without arcmap echoes"),
            "{e}"
        );
    }

    /// An MCAP of the given records, framed by hand (no CRCs: a data end and
    /// a footer of zeros), for records no writer would put there.
    fn raw_mcap(records: &[(u8, Vec<u8>)]) -> Vec<u8> {
        use mcap::records::op;
        let string = |s: &str| {
            let mut b = (s.len() as u32).to_le_bytes().to_vec();
            b.extend_from_slice(s.as_bytes());
            b
        };
        let mut header = string("");
        header.extend(string("test"));
        let mut all = vec![(op::HEADER, header)];
        all.extend_from_slice(records);
        all.push((op::FOOTER, vec![0; 20]));
        let mut out = mcap::MAGIC.to_vec();
        for (opcode, body) in all {
            out.push(opcode);
            out.extend_from_slice(&(body.len() as u64).to_le_bytes());
            out.extend_from_slice(&body);
        }
        out.extend_from_slice(mcap::MAGIC);
        out
    }

    fn channel_record(id: u16, topic: &str) -> (u8, Vec<u8>) {
        let mut b = id.to_le_bytes().to_vec();
        b.extend_from_slice(&0u16.to_le_bytes());
        for s in [topic, "json"] {
            b.extend_from_slice(&(s.len() as u32).to_le_bytes());
            b.extend_from_slice(s.as_bytes());
        }
        b.extend_from_slice(&0u32.to_le_bytes());
        (mcap::records::op::CHANNEL, b)
    }

    #[test]
    fn a_channel_redefined_with_another_topic_is_refused() {
        let same = raw_mcap(&[channel_record(1, ECHO_TOPIC), channel_record(1, ECHO_TOPIC)]);
        // A repeated identical channel (as summaries repeat them) is fine:
        // this log fails later, for its missing metadata.
        let e = read_echo_set(&same[..]).unwrap_err();
        assert!(e.to_string().contains("metadata"), "{e}");
        let other = raw_mcap(&[channel_record(1, ECHO_TOPIC), channel_record(1, "/other")]);
        let e = read_echo_set(&other[..]).unwrap_err();
        assert!(matches!(e, EchoLogError::Corrupt(_)), "{e}");
        assert!(e.to_string().contains("again as '/other'"), "{e}");
    }

    #[test]
    fn an_uncompressed_chunk_must_announce_its_own_size() {
        let (opcode, body) = channel_record(1, ECHO_TOPIC);
        let mut records = vec![opcode];
        records.extend_from_slice(&(body.len() as u64).to_le_bytes());
        records.extend_from_slice(&body);
        let chunk = |announced: u64| {
            let mut b = vec![0; 16];
            b.extend_from_slice(&announced.to_le_bytes());
            b.extend_from_slice(&0u32.to_le_bytes()); // no CRC
            b.extend_from_slice(&0u32.to_le_bytes()); // no compression
            b.extend_from_slice(&(records.len() as u64).to_le_bytes());
            b.extend_from_slice(&records);
            raw_mcap(&[(mcap::records::op::CHUNK, b)])
        };
        let e = read_echo_set(&chunk(records.len() as u64)[..]).unwrap_err();
        assert!(e.to_string().contains("metadata"), "{e}");
        for lie in [0, 1 << 62] {
            let e = read_echo_set(&chunk(lie)[..]).unwrap_err();
            assert!(matches!(e, EchoLogError::Corrupt(_)), "{lie}: {e}");
        }
    }

    #[test]
    fn a_message_in_the_summary_section_is_refused() {
        let mut message = 1u16.to_le_bytes().to_vec();
        message.extend_from_slice(&7u32.to_le_bytes());
        message.extend_from_slice(&[0; 16]);
        message.extend_from_slice(b"{}");
        let log = raw_mcap(&[
            channel_record(1, ECHO_TOPIC),
            (mcap::records::op::DATA_END, vec![0; 4]),
            (mcap::records::op::MESSAGE, message),
        ]);
        let e = read_echo_set(&log[..]).unwrap_err();
        assert!(matches!(e, EchoLogError::Corrupt(_)), "{e}");
        assert!(
            e.to_string().contains("message 7 lies in the summary"),
            "{e}"
        );
    }

    /// Writes a log by hand with the given metadata and message bodies.
    fn handmade(metadata: BTreeMap<String, String>, messages: &[Vec<u8>]) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::WriteOptions::new()
                .compression(None)
                .create(&mut out)
                .unwrap();
            w.write_metadata(&mcap::records::Metadata {
                name: SCENARIO_METADATA.into(),
                metadata,
            })
            .unwrap();
            let s = w
                .add_schema(ECHO_SCHEMA_NAME, "jsonschema", ECHO_SCHEMA.as_bytes())
                .unwrap();
            let ch = w
                .add_channel(s, ECHO_TOPIC, "json", &BTreeMap::new())
                .unwrap();
            for (i, m) in messages.iter().enumerate() {
                w.write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id: ch,
                        sequence: i as u32,
                        log_time: 0,
                        publish_time: 0,
                    },
                    m,
                )
                .unwrap();
            }
            w.finish().unwrap();
        }
        out.into_inner()
    }

    fn messages_of(set: &EchoSet) -> Vec<Vec<u8>> {
        set.echoes
            .iter()
            .map(|e| serde_json::to_vec(&EchoMessage::from_echo(e)).unwrap())
            .collect()
    }

    #[test]
    fn handmade_log_with_the_same_content_reads_back() {
        // Another writer's layout (seeking, chunk sizes) reads the same.
        let set = sample_set();
        let bytes = handmade(
            scenario_metadata(&set.scenario, set.echoes.len()).unwrap(),
            &messages_of(&set),
        );
        assert_eq!(read_echo_set(&bytes[..]).unwrap(), set);
    }

    #[test]
    fn nan_or_negative_path_names_the_message() {
        let set = sample_set();
        let mut msgs = messages_of(&set);
        let mut v: serde_json::Value = serde_json::from_slice(&msgs[3]).unwrap();
        v["path_length"] = serde_json::json!(-0.5);
        msgs[3] = serde_json::to_vec(&v).unwrap();
        let bytes = handmade(
            scenario_metadata(&set.scenario, set.echoes.len()).unwrap(),
            &msgs,
        );
        let e = read_echo_set(&bytes[..]).unwrap_err();
        assert!(
            matches!(e, EchoLogError::InvalidEcho { index: 3, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("path_length"), "{e}");

        // JSON has no NaN: a writer that emits the bare token is refused too.
        let mut msgs = messages_of(&set);
        let text = String::from_utf8(msgs[5].clone()).unwrap();
        let pos = text.find("\"path_length\":").unwrap() + "\"path_length\":".len();
        let end = pos + text[pos..].find(',').unwrap();
        msgs[5] = format!("{}NaN{}", &text[..pos], &text[end..]).into_bytes();
        let bytes = handmade(
            scenario_metadata(&set.scenario, set.echoes.len()).unwrap(),
            &msgs,
        );
        let e = read_echo_set(&bytes[..]).unwrap_err();
        assert!(
            matches!(e, EchoLogError::InvalidEcho { index: 5, .. }),
            "{e}"
        );
    }

    /// `msg` (an echo message's JSON) with `key` set to `value`.
    fn set_field(msg: &mut Vec<u8>, key: &str, value: serde_json::Value) {
        let mut v: serde_json::Value = serde_json::from_slice(msg).unwrap();
        v[key] = value;
        *msg = serde_json::to_vec(&v).unwrap();
    }

    /// A log of `set`'s scenario holding the echo messages `msgs`.
    fn log_of(set: &EchoSet, msgs: &[Vec<u8>]) -> Vec<u8> {
        handmade(scenario_metadata(&set.scenario, msgs.len()).unwrap(), msgs)
    }

    /// Several blocks of messages, decoded while the reading goes on: the
    /// first invalid message in log order is the error, whichever block a
    /// decoder finished first, and it wins over damage further on.
    #[test]
    fn the_first_invalid_echo_in_log_order_wins_across_blocks() {
        let set = sample_set();
        let one = messages_of(&set);
        let n = 3 * DECODE_BLOCK + 100;
        let many: Vec<Vec<u8>> = one.iter().cycle().take(n).cloned().collect();
        let spoil = |msgs: &mut Vec<Vec<u8>>, k: usize| {
            set_field(&mut msgs[k], "path_length", serde_json::json!(-0.5))
        };
        let log = |msgs: &[Vec<u8>]| log_of(&set, msgs);
        let bad_at = |r: Result<EchoSet, EchoLogError>| match r {
            Err(EchoLogError::InvalidEcho { index, .. }) => Some(index),
            _ => None,
        };
        assert_eq!(read_echo_set(&log(&many)[..]).unwrap().echoes.len(), n);
        let mut msgs = many.clone();
        spoil(&mut msgs, 2 * DECODE_BLOCK + 7);
        spoil(&mut msgs, DECODE_BLOCK + 3);
        let bytes = log(&msgs);
        for threads in [1, 2, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let read = |b: &[u8]| pool.install(|| read_echo_set(b));
            assert_eq!(bad_at(read(&bytes)), Some(DECODE_BLOCK + 3), "{threads}");
            // Cut at two thirds: damage after the invalid message.
            let cut = &bytes[..bytes.len() * 2 / 3];
            assert_eq!(bad_at(read(cut)), Some(DECODE_BLOCK + 3), "{threads}");
            // Without the invalid messages, the damage is the error.
            let clean = log(&many);
            let e = read(&clean[..clean.len() * 2 / 3]).unwrap_err();
            assert!(!matches!(e, EchoLogError::InvalidEcho { .. }), "{e}");
        }
    }

    #[test]
    fn many_blocks_in_flight_or_decoded_by_the_reader_keep_log_order() {
        // Twelve blocks: more than the pool is handed at once, so the
        // reading thread decodes some itself.
        let set = sample_set();
        let one = messages_of(&set);
        let n = 12 * DECODE_BLOCK + 5;
        let mut msgs: Vec<Vec<u8>> = one.iter().cycle().take(n).cloned().collect();
        // Each echo told apart by its time.
        for (k, m) in msgs.iter_mut().enumerate() {
            set_field(m, "time", serde_json::json!(k as f64 * 0.5));
        }
        let clean = log_of(&set, &msgs);
        let mut spoilt = msgs.clone();
        for k in [10 * DECODE_BLOCK + 1, 9 * DECODE_BLOCK + 2] {
            set_field(&mut spoilt[k], "path_length", serde_json::json!(-0.5));
        }
        let spoilt = log_of(&set, &spoilt);
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let read = pool.install(|| read_echo_set(&clean[..])).unwrap();
            assert_eq!(read.echoes.len(), n);
            for (k, e) in read.echoes.iter().enumerate() {
                assert_eq!(e.time, k as f64 * 0.5, "{threads} threads, echo {k}");
            }
            match pool.install(|| read_echo_set(&spoilt[..])) {
                Err(EchoLogError::InvalidEcho { index, .. }) => {
                    assert_eq!(index, 9 * DECODE_BLOCK + 2, "{threads} threads")
                }
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn writing_an_invalid_echo_is_refused() {
        let mut set = sample_set();
        set.echoes[2].path_length = f64::NAN;
        let mut v = Vec::new();
        let e = write_echo_set_stream(&set, &mut v).unwrap_err();
        assert!(e.to_string().contains("echo 2"), "{e}");
        assert!(v.is_empty(), "nothing written before the check");

        let mut set = sample_set();
        set.echoes[4].pair_id = 99;
        let e = write_echo_set_stream(&set, &mut Vec::new()).unwrap_err();
        assert!(e.to_string().contains("pair_id 99"), "{e}");
    }

    #[test]
    fn reading_an_echo_of_an_unknown_pose_is_refused() {
        let set = sample_set();
        let mut msgs = messages_of(&set);
        let mut v: serde_json::Value = serde_json::from_slice(&msgs[1]).unwrap();
        v["pair_id"] = serde_json::json!(1000);
        msgs[1] = serde_json::to_vec(&v).unwrap();
        let bytes = handmade(
            scenario_metadata(&set.scenario, set.echoes.len()).unwrap(),
            &msgs,
        );
        let e = read_echo_set(&bytes[..]).unwrap_err();
        assert!(
            matches!(e, EchoLogError::InvalidEcho { index: 1, .. }),
            "{e}"
        );
    }

    #[test]
    fn a_world_no_loop_can_bound_is_refused_on_reading() {
        type Edit = fn(&mut World);
        let cases: [(&str, Edit); 4] = [
            ("radial", |w| {
                w.scoring = Scoring::Radial {
                    centre: Point2::new(1.0, 1.0),
                    inner_radius: 0.05,
                    outer_radius: 1.0,
                    lines: 4_000_000_000,
                }
            }),
            ("bounds", |w| w.bounds = Aabb::new((2.0, 2.0), (0.0, 0.0))),
            ("segment", |w| {
                w.segments[0] = Segment::new((0.0, 0.0), (1e9, 0.0))
            }),
            ("radius", |w| {
                w.scoring = Scoring::Radial {
                    centre: Point2::new(1.0, 1.0),
                    inner_radius: 0.0,
                    outer_radius: 1e300,
                    lines: 360,
                }
            }),
        ];
        for (name, edit) in cases {
            let mut set = sample_set();
            edit(&mut set.scenario.world);
            let md = scenario_metadata(&set.scenario, set.echoes.len()).unwrap();
            let e = read_echo_set(&handmade(md, &messages_of(&set))[..]).unwrap_err();
            assert!(
                matches!(e, EchoLogError::InvalidScenario(ref m) if m.contains("world")),
                "{name}: {e}"
            );
        }
    }

    #[test]
    fn metadata_that_disagrees_with_the_scenario_is_refused() {
        let set = sample_set();
        for (key, value) in [("world", "elsewhere"), ("seed", "7"), ("pose_count", "99")] {
            let mut md = scenario_metadata(&set.scenario, set.echoes.len()).unwrap();
            md.insert(key.into(), value.into());
            let e = read_echo_set(&handmade(md, &messages_of(&set))[..]).unwrap_err();
            assert!(
                matches!(e, EchoLogError::InvalidScenario(ref m) if m.contains(key)),
                "{key}: {e}"
            );
        }
    }

    #[test]
    fn a_scenario_that_does_not_parse_is_named_whatever_the_threads() {
        // The scenario is parsed on the pool while the echoes are read:
        // its error (or its absence) is reported as a reader that parsed
        // it at the end would, with one thread or more.
        let set = sample_set();
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut md = scenario_metadata(&set.scenario, set.echoes.len()).unwrap();
            let json = md.get_mut("scenario").unwrap();
            json.truncate(json.len() / 2);
            let log = handmade(md, &messages_of(&set));
            let e = pool.install(|| read_echo_set(&log[..])).unwrap_err();
            assert!(
                matches!(e, EchoLogError::InvalidScenario(ref m) if m.starts_with("'scenario' does not parse: EOF")),
                "{threads}: {e}"
            );
            let mut md = scenario_metadata(&set.scenario, set.echoes.len()).unwrap();
            md.remove("scenario");
            let log = handmade(md, &messages_of(&set));
            let e = pool.install(|| read_echo_set(&log[..])).unwrap_err();
            assert!(
                matches!(e, EchoLogError::InvalidScenario(ref m) if m.contains("no 'scenario' key")),
                "{threads}: {e}"
            );
            let log = handmade(
                scenario_metadata(&set.scenario, set.echoes.len()).unwrap(),
                &messages_of(&set),
            );
            assert_eq!(pool.install(|| read_echo_set(&log[..])).unwrap(), set);
        }
    }

    #[test]
    fn unsupported_version_and_missing_metadata_are_refused() {
        let set = sample_set();
        let mut md = scenario_metadata(&set.scenario, set.echoes.len()).unwrap();
        md.insert("format_version".into(), "99".into());
        let e = read_echo_set(&handmade(md, &messages_of(&set))[..]).unwrap_err();
        assert!(
            matches!(e, EchoLogError::UnsupportedVersion { ref found, .. } if found == "99"),
            "{e}"
        );

        let mut md = scenario_metadata(&set.scenario, set.echoes.len()).unwrap();
        md.remove("scenario");
        let e = read_echo_set(&handmade(md, &messages_of(&set))[..]).unwrap_err();
        assert!(matches!(e, EchoLogError::InvalidScenario(_)), "{e}");

        let mut md = scenario_metadata(&set.scenario, set.echoes.len()).unwrap();
        md.insert("echo_count".into(), "1".into());
        let e = read_echo_set(&handmade(md, &messages_of(&set))[..]).unwrap_err();
        assert!(matches!(e, EchoLogError::Corrupt(_)), "{e}");
    }

    /// The fields of a message as bits, to compare decodings exactly.
    fn bits(m: &EchoMessage) -> Vec<u64> {
        let mut v = vec![m.time.to_bits(), m.pair_id as u64, m.firing as u64];
        for p in [m.transmitter, m.receiver, m.pair_position] {
            v.extend(p.iter().map(|x| x.to_bits()));
        }
        v.extend([m.bearing, m.half_beamwidth, m.path_length].map(f64::to_bits));
        v
    }

    #[test]
    fn messages_as_written_decode_to_serde_s_bits() {
        // Floats of every magnitude and awkward decimal forms, written as
        // the writer writes them: the direct decoding takes them all and
        // gives serde_json's values bit for bit.
        let mut rng = crate::test_rng::Lcg(17);
        let mut float = |k: usize| -> f64 {
            let x = match k % 4 {
                0 => f64::from_bits(rng.next_u64()),
                1 => rng.unit() * 10.0,
                2 => (rng.unit() - 0.5) * 1e-300,
                _ => ((rng.unit() * 1e6).round() / 1e3) - 500.0,
            };
            if x.is_finite() {
                x
            } else {
                0.1
            }
        };
        for k in 0..4000 {
            let e = Echo {
                time: float(k),
                pair_id: (k * 7919) as u32,
                firing: Firing::ALL[k % 4],
                transmitter: Point2::new(float(k + 1), float(k + 2)),
                receiver: Point2::new(float(k + 3), float(k)),
                pair_position: Point2::new(float(k + 1), -0.0),
                bearing: float(k + 2),
                half_beamwidth: float(k + 3),
                path_length: float(k),
            };
            let data = serde_json::to_vec(&EchoMessage::from_echo(&e)).unwrap();
            let fast = decode_as_written(&data).expect("as written");
            let slow: EchoMessage = serde_json::from_slice(&data).unwrap();
            assert_eq!(
                bits(&fast),
                bits(&slow),
                "{}",
                String::from_utf8_lossy(&data)
            );
        }
    }

    #[test]
    fn decimals_read_directly_are_correctly_rounded() {
        // 1 to 24 digits with the point anywhere: below and above 2^53,
        // fractions up to 23 digits, both signs; as `f64::from_str` reads
        // them.
        let mut rng = crate::test_rng::Lcg(23);
        for k in 0..20000 {
            let digits = 2 + k % 23;
            let text: String = (0..digits)
                .map(|_| char::from(b'0' + (rng.next_u64() % 10) as u8))
                .collect();
            let point = 1 + (rng.next_u64() as usize) % (digits - 1);
            let (int, frac) = text.split_at(point);
            let int = int.trim_start_matches('0');
            let int = if int.is_empty() { "0" } else { int };
            let sign = if k % 3 == 0 { "-" } else { "" };
            let token = format!("{sign}{int}.{frac}");
            let want: f64 = token.parse().unwrap();
            let got = read_float(&token).expect("a JSON number");
            assert_eq!(got.to_bits(), want.to_bits(), "{token}");
        }
        for token in ["9007199254740993.0", "1.5e3", "-0.0", "2.5E-3"] {
            let want: f64 = token.parse().unwrap();
            assert_eq!(read_float(token).map(f64::to_bits), Some(want.to_bits()));
        }
        for token in ["1", "-", "1.", ".5", "01.5", "1e", "1.5e+", "1e400"] {
            assert_eq!(read_float(token), None, "{token}");
        }
    }

    #[test]
    fn eight_digits_reads_eight_digits_and_nothing_else() {
        let mut rng = crate::test_rng::Lcg(29);
        for _ in 0..20000 {
            let digits: [u8; 8] = std::array::from_fn(|_| b'0' + (rng.next_u64() % 10) as u8);
            let want: u64 = std::str::from_utf8(&digits).unwrap().parse().unwrap();
            assert_eq!(eight_digits(u64::from_le_bytes(digits)), Some(want));
            // Any one byte that is not a digit, in any place: the bytes next
            // to '0' and '9', and ones whose low nibble is a digit's.
            let mut other = digits;
            let place = (rng.next_u64() % 8) as usize;
            other[place] = match rng.next_u64() % 6 {
                0 => b'/',
                1 => b':',
                2 => b'.',
                3 => 0xB0 + (rng.next_u64() % 10) as u8,
                4 => 0x10 + (rng.next_u64() % 10) as u8,
                _ => loop {
                    let b = rng.next_u64() as u8;
                    if !b.is_ascii_digit() {
                        break b;
                    }
                },
            };
            assert_eq!(eight_digits(u64::from_le_bytes(other)), None, "{other:?}");
        }
    }

    /// A whole token read as [`Cursor::float`] reads it.
    fn read_float(token: &str) -> Option<f64> {
        let mut at = Cursor {
            text: token,
            pos: 0,
        };
        at.float().filter(|_| at.pos == token.len())
    }

    #[test]
    fn messages_laid_out_otherwise_are_left_to_serde() {
        let e = sample_set().echoes[1];
        let written =
            String::from_utf8(serde_json::to_vec(&EchoMessage::from_echo(&e)).unwrap()).unwrap();
        assert!(decode_as_written(written.as_bytes()).is_some());
        let no_range = written[..written.find(",\"range\"").unwrap()].to_string() + "}";
        assert!(decode_as_written(no_range.as_bytes()).is_some());
        let time = written.split(',').next().unwrap().to_string();
        let others = [
            written.replace(":", ": "),
            written.clone() + " ",
            written.replacen(&time, "{\"time\":-0", 1),
            written.replacen(&time, "{\"time\":1e400", 1),
            written.replacen(&time, "{\"time\":01.5", 1),
            written.replacen(&time, "{\"time\":1.", 1),
            written.replacen(&time, "{\"time\":.5", 1),
            written.replacen(&time, "{\"time\":+1.5", 1),
            written.replacen("\"pair_id\":", "\"pair_id\":0", 1),
            written.replacen("\"firing\":\"", "\"firing\":\"x", 1),
            written.replacen("}", ",\"extra\":1}", 1),
            written.replacen("}", ",\"range\":\"none\"}", 1),
        ];
        for text in &others {
            assert!(decode_as_written(text.as_bytes()).is_none(), "{text}");
        }
        // Through the reader: the same echo either way.
        assert_eq!(decode_echo(0, no_range.as_bytes()).unwrap(), e);
        assert_eq!(decode_echo(0, others[0].as_bytes()).unwrap(), e);
    }

    #[test]
    fn schema_is_json_and_names_every_field() {
        let v: serde_json::Value = serde_json::from_str(ECHO_SCHEMA).unwrap();
        let msg = serde_json::to_value(EchoMessage::from_echo(&sample_set().echoes[0])).unwrap();
        let props = v["properties"].as_object().unwrap();
        for key in msg.as_object().unwrap().keys() {
            assert!(props.contains_key(key), "schema lacks {key}");
        }
        for req in v["required"].as_array().unwrap() {
            assert!(msg.get(req.as_str().unwrap()).is_some());
        }
    }
}
