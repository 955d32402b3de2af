//! ROS 2 out: maps as `nav_msgs/msg/OccupancyGrid` and Nav2 `map_server`
//! YAML + PGM, and readings as `sensor_msgs/msg/Range` with TF, written as
//! MCAP with CDR messages and `ros2msg` schemas (what `ros2 bag record -s
//! mcap` writes, and Foxglove and RViz read).
//!
//! Values (see `docs/ros2.md`): a binary map's occupied cells are 100 and
//! the others 0; BU's probability `p` is `round(100 p)`; the vote grid is
//! scaled to `round(100 v / max)`. No cell is -1 (unknown): the binary
//! methods keep reflection points only and BU's own prior stands for "not
//! seen", so arcmap has no separate notion of unknown to give.
//!
//! ```
//! use arcmap_core::{GridSpec, Map, Point2};
//! use arcmap_ros2::export::{occupancy_grid_cdr, GridMessage};
//! let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.5, 2, 1).unwrap();
//! let msg = GridMessage { frame_id: "map", stamp_ns: 0, spec, cells: vec![0, 100] };
//! let bytes = occupancy_grid_cdr(&msg);
//! assert_eq!(&bytes[bytes.len() - 2..], &[0, 100]);
//! ```

use arcmap_core::{GridSpec, ProcessedMap, VoteGrid};
use std::collections::BTreeMap;

/// The `ros2msg` definition of `nav_msgs/msg/OccupancyGrid`, with its
/// dependencies as rosbag2 writes them.
pub const OCCUPANCY_GRID_DEFINITION: &str = "std_msgs/Header header\nMapMetaData info\nint8[] data\n\
================================================================================\n\
MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
================================================================================\n\
MSG: nav_msgs/MapMetaData\nbuiltin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n\
================================================================================\n\
MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n\
================================================================================\n\
MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n\
================================================================================\n\
MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";

/// The `ros2msg` definition of `sensor_msgs/msg/Range`.
pub const RANGE_DEFINITION: &str = "uint8 ULTRASOUND=0\nuint8 INFRARED=1\nstd_msgs/Header header\nuint8 radiation_type\nfloat32 field_of_view\nfloat32 min_range\nfloat32 max_range\nfloat32 range\n\
================================================================================\n\
MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";

/// The `ros2msg` definition of `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE_DEFINITION: &str = "geometry_msgs/TransformStamped[] transforms\n\
================================================================================\n\
MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n\
================================================================================\n\
MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n\
================================================================================\n\
MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n\
================================================================================\n\
MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n\
================================================================================\n\
MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";

/// A little-endian CDR writer (`CDR_LE`): alignment counts from the end of
/// the 4-byte encapsulation header, as the reader in [`crate::cdr`] expects.
struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    fn new() -> CdrWriter {
        CdrWriter {
            buf: vec![0, 1, 0, 0],
        }
    }
    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }
    fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A length that does not fit CDR's u32 is clamped; callers keep their
    /// strings and grids far below 4 GiB (a grid is checked by `GridSpec`).
    fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
    fn string(&mut self, s: &str) {
        self.len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    fn stamp(&mut self, ns: i64) {
        let sec = i32::try_from(ns.div_euclid(1_000_000_000)).unwrap_or(i32::MAX);
        self.i32(sec);
        // rem_euclid of 1e9 lies in [0, 1e9): it fits.
        self.u32(ns.rem_euclid(1_000_000_000) as u32);
    }
    fn header(&mut self, ns: i64, frame: &str) {
        self.stamp(ns);
        self.string(frame);
    }
}

/// One `nav_msgs/msg/OccupancyGrid`.
#[derive(Debug, Clone, PartialEq)]
pub struct GridMessage<'a> {
    /// `header.frame_id`: the frame the grid's origin is given in.
    pub frame_id: &'a str,
    /// `header.stamp` and `info.map_load_time`, nanoseconds.
    pub stamp_ns: i64,
    /// The layout: `info.resolution`, `width`, `height`, `origin` (the
    /// lower-left corner of cell (0, 0), no rotation).
    pub spec: GridSpec,
    /// `data`: row-major, row 0 at the bottom (arcmap's order is ROS's),
    /// 0..=100 or -1.
    pub cells: Vec<i8>,
}

/// A map's cells as OccupancyGrid values: binary 0/100, BU `round(100 p)`.
pub fn map_cells(map: &ProcessedMap) -> Vec<i8> {
    match map {
        ProcessedMap::Binary(m) => m
            .values()
            .iter()
            .map(|&v| if v > 0 { 100 } else { 0 })
            .collect(),
        ProcessedMap::Graded(m) => m.values().iter().map(|&p| percent(f64::from(p))).collect(),
    }
}

/// The vote grid as OccupancyGrid values: `round(100 v / max)`, all 0 for
/// a grid without votes.
pub fn vote_cells(votes: &VoteGrid) -> Vec<i8> {
    let max = votes.votes().iter().copied().max().unwrap_or(0);
    if max == 0 {
        return vec![0; votes.votes().len()];
    }
    votes
        .votes()
        .iter()
        .map(|&v| percent(f64::from(v) / f64::from(max)))
        .collect()
}

/// `round(100 p)` for `p` in [0, 1] (clamped; NaN as 0).
fn percent(p: f64) -> i8 {
    let p = if p.is_nan() { 0.0 } else { p.clamp(0.0, 1.0) };
    // In [0, 100]: the cast cannot truncate.
    (100.0 * p).round() as i8
}

/// The CDR bytes (`CDR_LE`) of an OccupancyGrid.
pub fn occupancy_grid_cdr(msg: &GridMessage<'_>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(msg.stamp_ns, msg.frame_id);
    w.stamp(msg.stamp_ns);
    // ROS's resolution is a float32.
    w.f32(msg.spec.resolution as f32);
    w.len(msg.spec.width);
    w.len(msg.spec.height);
    for v in [
        msg.spec.origin.x,
        msg.spec.origin.y,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
    ] {
        w.f64(v);
    }
    w.len(msg.cells.len());
    w.buf.extend(msg.cells.iter().map(|&c| c.to_le_bytes()[0]));
    w.buf
}

/// One `sensor_msgs/msg/Range` (ULTRASOUND).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeMessage<'a> {
    /// `header.stamp`, nanoseconds.
    pub stamp_ns: i64,
    /// `header.frame_id`: the sensor's frame (it looks along +x).
    pub frame_id: &'a str,
    /// Full cone angle, radians.
    pub field_of_view: f32,
    /// Shortest range the sensor reports, metres.
    pub min_range: f32,
    /// Longest range the sensor reports, metres.
    pub max_range: f32,
    /// The reading, metres.
    pub range: f32,
}

/// The CDR bytes (`CDR_LE`) of a Range message.
pub fn range_cdr(msg: &RangeMessage<'_>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.header(msg.stamp_ns, msg.frame_id);
    w.u8(0);
    w.f32(msg.field_of_view);
    w.f32(msg.min_range);
    w.f32(msg.max_range);
    w.f32(msg.range);
    w.buf
}

/// One planar `geometry_msgs/msg/TransformStamped`: `child` at (x, y) with
/// yaw in `parent`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarTransform<'a> {
    /// `header.stamp`, nanoseconds.
    pub stamp_ns: i64,
    /// `header.frame_id`.
    pub parent: &'a str,
    /// `child_frame_id`.
    pub child: &'a str,
    /// Translation x, metres.
    pub x: f64,
    /// Translation y, metres.
    pub y: f64,
    /// Rotation about z, radians.
    pub yaw: f64,
}

/// The CDR bytes (`CDR_LE`) of a `tf2_msgs/msg/TFMessage`.
pub fn tf_message_cdr(transforms: &[PlanarTransform<'_>]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.len(transforms.len());
    for t in transforms {
        w.header(t.stamp_ns, t.parent);
        w.string(t.child);
        let (s, c) = (t.yaw / 2.0).sin_cos();
        for v in [t.x, t.y, 0.0, 0.0, 0.0, s, c] {
            w.f64(v);
        }
    }
    w.buf
}

/// Why a bag could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The MCAP writer failed.
    #[error("cannot write the MCAP file: {0}")]
    Mcap(#[from] mcap::McapError),
}

/// An MCAP file of CDR messages with `ros2msg` schemas, in memory (the
/// caller writes it out whole, atomically).
pub struct BagWriter {
    writer: mcap::Writer<std::io::Cursor<Vec<u8>>>,
    channels: BTreeMap<String, (u16, u32)>,
    schemas: BTreeMap<&'static str, u16>,
}

impl BagWriter {
    /// A new bag, profile `ros2`, zstd chunks when `zstd` (as `ros2 bag
    /// record -s mcap` writes by default), else uncompressed chunks.
    pub fn new(zstd: bool) -> Result<BagWriter, ExportError> {
        let compression = zstd.then_some(mcap::Compression::Zstd);
        // The mcap crate repeats schemas and channels in the summary in
        // hash-map order, which changes from run to run. Without them (and
        // so without chunk indexes, which readers use only with the
        // channels) the file is byte-deterministic; readers then read it
        // from the start, as any unindexed MCAP. The statistics stay.
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(compression)
            .emit_summary_records(false)
            .emit_statistics(true)
            .create(std::io::Cursor::new(Vec::new()))?;
        Ok(BagWriter {
            writer,
            channels: BTreeMap::new(),
            schemas: BTreeMap::new(),
        })
    }

    /// Writes one CDR message of type `schema` (whose definition is
    /// `definition`) on `topic`, logged at `log_ns`.
    pub fn write(
        &mut self,
        topic: &str,
        schema: &'static str,
        definition: &'static str,
        log_ns: u64,
        cdr: &[u8],
    ) -> Result<(), ExportError> {
        let schema_id = match self.schemas.get(schema) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(schema, "ros2msg", definition.as_bytes())?;
                self.schemas.insert(schema, id);
                id
            }
        };
        let (channel_id, sequence) = match self.channels.get(topic) {
            Some(&c) => c,
            None => {
                let id = self
                    .writer
                    .add_channel(schema_id, topic, "cdr", &BTreeMap::new())?;
                (id, 0)
            }
        };
        self.channels
            .insert(topic.to_string(), (channel_id, sequence + 1));
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence,
                log_time: log_ns,
                publish_time: log_ns,
            },
            cdr,
        )?;
        Ok(())
    }

    /// Ends the file and returns its bytes.
    pub fn finish(mut self) -> Result<Vec<u8>, ExportError> {
        self.writer.finish()?;
        Ok(self.writer.into_inner().into_inner())
    }
}

/// Writes a grid on `topic` as an OccupancyGrid.
pub fn write_grid(
    bag: &mut BagWriter,
    topic: &str,
    msg: &GridMessage<'_>,
) -> Result<(), ExportError> {
    let log = u64::try_from(msg.stamp_ns).unwrap_or(0);
    bag.write(
        topic,
        "nav_msgs/msg/OccupancyGrid",
        OCCUPANCY_GRID_DEFINITION,
        log,
        &occupancy_grid_cdr(msg),
    )
}

/// The frames and topics of [`simulated_bag`].
pub mod sim_names {
    /// The fixed frame.
    pub const ODOM: &str = "odom";
    /// The pair's centre, x along its line of sight.
    pub const BASE: &str = "base_link";
    /// Transducer a's frame and Range topic.
    pub const SONAR_A: (&str, &str) = ("sonar_a", "/sonar/a");
    /// Transducer b's frame and Range topic.
    pub const SONAR_B: (&str, &str) = ("sonar_b", "/sonar/b");
}

/// Seconds to whole nanoseconds (ROS stamps); negative or non-finite
/// times (never in a simulated log) as 0.
fn seconds_to_ns(t: f64) -> i64 {
    if t.is_finite() && t > 0.0 {
        // Far below i64::MAX for any log: 292 years.
        (t * 1e9).round() as i64
    } else {
        0
    }
}

/// A simulated echo set's monostatic readings (aa, bb) as a ROS 2 bag:
/// `sensor_msgs/msg/Range` on `/sonar/a` (frame `sonar_a`) and `/sonar/b`
/// (`sonar_b`) at each echo's time, `odom -> base_link` on `/tf` at the
/// pose of the pair at every such time (and at each pose's own time), and
/// `base_link -> sonar_a/sonar_b` on `/tf_static` (the transducers
/// `separation / 2` either side of the centre, both looking along +x).
/// Readings are stamped exactly at a TF sample, so importing the bag takes
/// the sampled pose, not an interpolation. Bistatic echoes (ab, ba) have no
/// Range message and are left out. `min_range` / `max_range` enclose every
/// reading (the sensor's `r_min`, and the longest reading or the
/// recording window's range). An echo whose `pair_id` names no pose has
/// no pose to place it with and is left out.
pub fn simulated_bag(set: &arcmap_core::EchoSet, zstd: bool) -> Result<Vec<u8>, ExportError> {
    use arcmap_core::Firing;
    use sim_names::*;
    let sensor = &set.scenario.sensor;
    let (a, b) = arcmap_core::echo::pair_transducers(
        &arcmap_core::Point2::new(0.0, 0.0),
        0.0,
        sensor.separation,
    );
    let mono: Vec<&arcmap_core::Echo> = set
        .echoes
        .iter()
        .filter(|e| e.firing.is_monostatic())
        .collect();
    let longest = mono.iter().map(|e| e.range()).fold(0.0, f64::max);
    let window = sensor.reach();
    let max_range = longest.max(window) as f32;
    let shortest = mono.iter().map(|e| e.range()).fold(sensor.r_min, f64::min);
    let min_range = shortest as f32;

    let mut bag = BagWriter::new(zstd)?;
    let statics = [
        PlanarTransform {
            stamp_ns: 0,
            parent: BASE,
            child: SONAR_A.0,
            x: a.x,
            y: a.y,
            yaw: 0.0,
        },
        PlanarTransform {
            stamp_ns: 0,
            parent: BASE,
            child: SONAR_B.0,
            x: b.x,
            y: b.y,
            yaw: 0.0,
        },
    ];
    bag.write(
        "/tf_static",
        "tf2_msgs/msg/TFMessage",
        TF_MESSAGE_DEFINITION,
        0,
        &tf_message_cdr(&statics),
    )?;
    // Per pose, the stamps it needs a TF sample at, in time order.
    let mut by_pose: BTreeMap<u32, Vec<&arcmap_core::Echo>> = BTreeMap::new();
    for e in &mono {
        by_pose.entry(e.pair_id).or_default().push(e);
    }
    let mut last_tf: Option<i64> = None;
    for pose in &set.scenario.poses {
        let readings = by_pose.remove(&pose.id).unwrap_or_default();
        let mut stamps = vec![seconds_to_ns(pose.time)];
        stamps.extend(readings.iter().map(|e| seconds_to_ns(e.time)));
        stamps.sort_unstable();
        stamps.dedup();
        for ns in stamps {
            // A stamp not after the last sample would give TF a second,
            // conflicting sample at one time.
            if last_tf.is_some_and(|l| ns <= l) {
                continue;
            }
            last_tf = Some(ns);
            let tf = PlanarTransform {
                stamp_ns: ns,
                parent: ODOM,
                child: BASE,
                x: pose.position.x,
                y: pose.position.y,
                yaw: pose.bearing,
            };
            bag.write(
                "/tf",
                "tf2_msgs/msg/TFMessage",
                TF_MESSAGE_DEFINITION,
                u64::try_from(ns).unwrap_or(0),
                &tf_message_cdr(&[tf]),
            )?;
        }
        for e in readings {
            let (frame, topic) = match e.firing {
                Firing::Aa => SONAR_A,
                _ => SONAR_B,
            };
            let ns = seconds_to_ns(e.time);
            let msg = RangeMessage {
                stamp_ns: ns,
                frame_id: frame,
                field_of_view: (2.0 * e.half_beamwidth) as f32,
                min_range,
                max_range,
                range: e.range() as f32,
            };
            bag.write(
                topic,
                "sensor_msgs/msg/Range",
                RANGE_DEFINITION,
                u64::try_from(ns).unwrap_or(0),
                &range_cdr(&msg),
            )?;
        }
    }
    bag.finish()
}

/// A Nav2 `map_server` map: the PGM picture and its YAML.
#[derive(Debug, Clone, PartialEq)]
pub struct Nav2Map {
    /// The YAML text (`image` names the PGM by its file name).
    pub yaml: String,
    /// The binary PGM (`P5`, 8 bit), top row first.
    pub pgm: Vec<u8>,
}

/// A map as Nav2's YAML + PGM pair, `negate: 0`, so a pixel `g` reads as
/// occupancy `(255 - g) / 255`. Binary maps: occupied 0 (black), else 254
/// (free), `mode: trinary`. BU: `g = 255 - round(255 p)`, `mode: scale`, so
/// that `map_server` keeps the probabilities between the thresholds as
/// grey levels.
pub fn nav2_map(map: &ProcessedMap, image: &str) -> Nav2Map {
    let spec = map.spec();
    let (grey, mode): (Vec<u8>, &str) = match map {
        ProcessedMap::Binary(m) => (
            m.values()
                .iter()
                .map(|&v| if v > 0 { 0 } else { 254 })
                .collect(),
            "trinary",
        ),
        ProcessedMap::Graded(m) => (
            m.values()
                .iter()
                .map(|&p| {
                    let p = if p.is_nan() { 0.0 } else { p.clamp(0.0, 1.0) };
                    // In [0, 255].
                    255 - (255.0 * f64::from(p)).round() as u8
                })
                .collect(),
            "scale",
        ),
    };
    let mut pgm = format!("P5\n{} {}\n255\n", spec.width, spec.height).into_bytes();
    pgm.reserve(grey.len());
    // PGM's first row is the top; arcmap's row 0 is the bottom.
    for row in (0..spec.height).rev() {
        pgm.extend_from_slice(&grey[row * spec.width..(row + 1) * spec.width]);
    }
    let yaml = format!(
        "image: {image}\nmode: {mode}\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n",
        spec.resolution, spec.origin.x, spec.origin.y
    );
    Nav2Map { yaml, pgm }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arcmap_core::{Map, Point2};

    #[test]
    fn an_occupancy_grid_reads_back_with_the_crates_own_reader() {
        let spec = GridSpec::new(Point2::new(-1.5, 2.25), 0.05, 3, 2).unwrap();
        let msg = GridMessage {
            frame_id: "odom",
            stamp_ns: 1_500_000_000,
            spec,
            cells: vec![0, 100, 50, -1, 0, 7],
        };
        let b = occupancy_grid_cdr(&msg);
        let mut r = crate::cdr::CdrReader::new(&b).unwrap();
        assert_eq!(r.i32("sec").unwrap(), 1);
        assert_eq!(r.u32("ns").unwrap(), 500_000_000);
        assert_eq!(r.string("frame").unwrap(), "odom");
        r.i32("sec").unwrap();
        r.u32("ns").unwrap();
        assert_eq!(r.f32("res").unwrap(), 0.05);
        assert_eq!(r.u32("w").unwrap(), 3);
        assert_eq!(r.u32("h").unwrap(), 2);
        assert_eq!(r.f64("x").unwrap(), -1.5);
        assert_eq!(r.f64("y").unwrap(), 2.25);
        for _ in 0..4 {
            r.f64("q").unwrap();
        }
        assert_eq!(r.f64("w").unwrap(), 1.0);
        assert_eq!(r.u32("len").unwrap(), 6);
        assert_eq!(r.remaining(), 6);
    }

    #[test]
    fn a_nav2_pgm_is_upright_and_bu_keeps_its_greys() {
        let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.1, 2, 2).unwrap();
        let bin = ProcessedMap::Binary(Map::from_values(spec, vec![1, 0, 0, 0]).unwrap());
        let n = nav2_map(&bin, "vt.pgm");
        // Bottom-left occupied: last row of the picture, first pixel.
        assert_eq!(&n.pgm[n.pgm.len() - 4..], &[254, 254, 0, 254]);
        assert!(n.yaml.contains("mode: trinary\n"));
        let bu = ProcessedMap::Graded(Map::from_values(spec, vec![0.0, 0.5, 1.0, 0.25]).unwrap());
        let n = nav2_map(&bu, "bu.pgm");
        assert_eq!(&n.pgm[n.pgm.len() - 4..], &[0, 191, 255, 127]);
        assert!(n.yaml.contains("mode: scale\n"));
    }
}
