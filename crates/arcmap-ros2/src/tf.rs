//! A TF buffer: the frame tree of `/tf_static` and `/tf` (or odometry), and
//! the pose of one frame in another at a given time, projected onto the
//! plane.
//!
//! As in tf2, every frame has at most one parent; an edge is static (valid
//! at all times) or dynamic (a time series). A lookup composes the edges
//! from both frames up to their nearest common ancestor. A dynamic edge is
//! interpolated between the two samples around the requested time (linear
//! translation, shortest-arc slerp of the rotation, which for planar
//! motion is shortest-arc yaw); a time outside an edge's samples is refused,
//! never extrapolated.

use crate::msgs::{Transform, TransformStamped};
use std::collections::{BTreeMap, BTreeSet};

/// A normalised rigid transform in 3-D: child coordinates -> parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid {
    /// Translation, metres.
    pub t: [f64; 3],
    /// Unit quaternion `[x, y, z, w]`.
    pub q: [f64; 4],
}

impl Rigid {
    /// The identity.
    pub const IDENTITY: Rigid = Rigid {
        t: [0.0; 3],
        q: [0.0, 0.0, 0.0, 1.0],
    };

    /// From a message's transform; `None` if a number is not finite or the
    /// quaternion is (nearly) zero.
    pub fn from_msg(tr: &Transform) -> Option<Rigid> {
        let [x, y, z, w] = tr.rotation;
        let n = (x * x + y * y + z * z + w * w).sqrt();
        let finite = tr
            .translation
            .iter()
            .chain(&tr.rotation)
            .all(|v| v.is_finite());
        if !finite || n < 1e-9 {
            return None;
        }
        Some(Rigid {
            t: tr.translation,
            q: [x / n, y / n, z / n, w / n],
        })
    }

    /// Rotates `v` by this transform's rotation.
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let [qx, qy, qz, qw] = self.q;
        // v' = v + 2 w (u x v) + 2 u x (u x v), u = (qx, qy, qz).
        let u = [qx, qy, qz];
        let c = cross(u, v);
        let cc = cross(u, c);
        [
            v[0] + 2.0 * (qw * c[0] + cc[0]),
            v[1] + 2.0 * (qw * c[1] + cc[1]),
            v[2] + 2.0 * (qw * c[2] + cc[2]),
        ]
    }

    /// `self * other`: first `other`, then `self`.
    pub fn then_parent(&self, other: &Rigid) -> Rigid {
        let r = self.rotate(other.t);
        Rigid {
            t: [r[0] + self.t[0], r[1] + self.t[1], r[2] + self.t[2]],
            q: qmul(self.q, other.q),
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Rigid {
        let qi = [-self.q[0], -self.q[1], -self.q[2], self.q[3]];
        let inv = Rigid { t: [0.0; 3], q: qi };
        let t = inv.rotate(self.t);
        Rigid {
            t: [-t[0], -t[1], -t[2]],
            q: qi,
        }
    }

    /// Interpolates at `s` in [0, 1] from `self` to `b`.
    pub fn interpolate(&self, b: &Rigid, s: f64) -> Rigid {
        let t = std::array::from_fn(|i| self.t[i] + (b.t[i] - self.t[i]) * s);
        Rigid {
            t,
            q: slerp(self.q, b.q, s),
        }
    }

    /// Projection onto the plane: `(x, y, yaw of the x axis)`; `None` when
    /// the x axis is (nearly) vertical and has no bearing.
    pub fn planar(&self) -> Option<(f64, f64, f64)> {
        let ax = self.rotate([1.0, 0.0, 0.0]);
        if ax[0].hypot(ax[1]) < 1e-6 {
            return None;
        }
        Some((self.t[0], self.t[1], ax[1].atan2(ax[0])))
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

fn slerp(a: [f64; 4], b: [f64; 4], s: f64) -> [f64; 4] {
    let dot: f64 = (0..4).map(|i| a[i] * b[i]).sum();
    // q and -q are the same rotation: take the short way round.
    let b = if dot < 0.0 { b.map(|v| -v) } else { b };
    // The angle between them from |b - a| and |b + a|, which stays accurate
    // for the small steps between TF samples (acos of the dot does not, and
    // the usual nlerp shortcut is off by 1e-8 rad there).
    let norm = |v: [f64; 4]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let diff = norm(std::array::from_fn(|i| b[i] - a[i]));
    let sum = norm(std::array::from_fn(|i| b[i] + a[i]));
    let theta = 2.0 * diff.atan2(sum);
    let (wa, wb) = if theta < 1e-12 {
        (1.0 - s, s)
    } else {
        let sin = theta.sin();
        (((1.0 - s) * theta).sin() / sin, (s * theta).sin() / sin)
    };
    let q: [f64; 4] = std::array::from_fn(|i| wa * a[i] + wb * b[i]);
    let n = norm(q);
    q.map(|v| v / n)
}

/// Why a transform was not added to the buffer.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Rejected {
    /// A frame name is empty, or parent and child are the same frame.
    #[error("frame names are empty or equal")]
    BadFrames,
    /// A number is not finite, or the quaternion is zero.
    #[error("the transform is not a finite rigid motion")]
    BadTransform,
    /// The child already has another parent (tf2 allows one).
    #[error("frame already has parent '{0}'")]
    SecondParent(String),
    /// A dynamic transform for an edge that is static, or the reverse.
    #[error("the edge is both static and dynamic")]
    StaticAndDynamic,
}

/// Why a pose could not be looked up.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LookupError {
    /// The frame appears in no transform.
    #[error("frame '{0}' is not named by any transform")]
    UnknownFrame(String),
    /// Following parents from a frame comes back to it.
    #[error("the TF tree has a loop: {}", .0.join(" -> "))]
    Loop(Vec<String>),
    /// The two frames are in different trees.
    #[error("frame '{frame}' (tree root '{frame_root}') is not connected to '{fixed}' (tree root '{fixed_root}')")]
    NotConnected {
        /// The frame looked up.
        frame: String,
        /// The root of its tree.
        frame_root: String,
        /// The fixed frame.
        fixed: String,
        /// The root of the fixed frame's tree.
        fixed_root: String,
    },
    /// The time lies outside the samples of a dynamic edge on the chain.
    #[error("time {time_ns} ns is outside the samples of '{parent}' -> '{child}' ({first_ns}..{last_ns} ns)")]
    OutsideSpan {
        /// Requested time, nanoseconds.
        time_ns: i64,
        /// The edge's parent frame.
        parent: String,
        /// The edge's child frame.
        child: String,
        /// Its first sample, nanoseconds.
        first_ns: i64,
        /// Its last sample, nanoseconds.
        last_ns: i64,
    },
    /// The frame's x axis is vertical in the fixed frame: no bearing.
    #[error("the x axis of frame '{0}' is vertical in the fixed frame")]
    Vertical(String),
}

#[derive(Debug, Clone)]
enum Edge {
    Static(Rigid),
    /// Samples sorted by time after [`TfBuffer::finish`]; one per time.
    Dynamic(Vec<(i64, Rigid)>),
}

/// The frame tree and its transforms over time.
#[derive(Debug, Clone, Default)]
pub struct TfBuffer {
    /// child -> (parent, edge).
    edges: BTreeMap<String, (String, Edge)>,
    frames: BTreeSet<String>,
}

/// A planar pose: position, metres, and the bearing of the frame's x axis,
/// radians counter-clockwise from the fixed frame's x axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Bearing of the x axis, radians, in `(-pi, pi]`.
    pub yaw: f64,
}

impl TfBuffer {
    /// An empty buffer.
    pub fn new() -> TfBuffer {
        TfBuffer::default()
    }

    /// Adds one transform (from `/tf_static` if `is_static`).
    pub fn add(&mut self, ts: &TransformStamped, is_static: bool) -> Result<(), Rejected> {
        let parent = &ts.header.frame_id;
        let child = &ts.child_frame_id;
        if parent.is_empty() || child.is_empty() || parent == child {
            return Err(Rejected::BadFrames);
        }
        let rigid = Rigid::from_msg(&ts.transform).ok_or(Rejected::BadTransform)?;
        match self.edges.get_mut(child) {
            Some((p, _)) if p != parent => return Err(Rejected::SecondParent(p.clone())),
            Some((_, edge)) => match (edge, is_static) {
                // A re-published static transform replaces the old one.
                (Edge::Static(r), true) => *r = rigid,
                (Edge::Dynamic(samples), false) => samples.push((ts.header.stamp_ns, rigid)),
                _ => return Err(Rejected::StaticAndDynamic),
            },
            None => {
                let edge = if is_static {
                    Edge::Static(rigid)
                } else {
                    Edge::Dynamic(vec![(ts.header.stamp_ns, rigid)])
                };
                self.edges.insert(child.clone(), (parent.clone(), edge));
                self.frames.insert(parent.clone());
                self.frames.insert(child.clone());
            }
        }
        Ok(())
    }

    /// Sorts the dynamic samples by time (stable; of samples with the same
    /// time the last one added is kept). Call once all are added.
    pub fn finish(&mut self) {
        for (_, edge) in self.edges.values_mut() {
            if let Edge::Dynamic(samples) = edge {
                samples.sort_by_key(|s| s.0);
                let mut kept: Vec<(i64, Rigid)> = Vec::with_capacity(samples.len());
                for s in samples.drain(..) {
                    match kept.last_mut() {
                        Some(last) if last.0 == s.0 => *last = s,
                        _ => kept.push(s),
                    }
                }
                *samples = kept;
            }
        }
    }

    /// Whether any transform names `frame`.
    pub fn knows(&self, frame: &str) -> bool {
        self.frames.contains(frame)
    }

    /// Every frame named, sorted.
    pub fn frames(&self) -> impl Iterator<Item = &str> {
        self.frames.iter().map(String::as_str)
    }

    /// Whether any edge is dynamic.
    pub fn has_dynamic(&self) -> bool {
        self.edges
            .values()
            .any(|(_, e)| matches!(e, Edge::Dynamic(_)))
    }

    /// The frames from `frame` up to its root, `frame` first.
    fn ancestry(&self, frame: &str) -> Result<Vec<String>, LookupError> {
        let mut chain = vec![frame.to_string()];
        let mut seen = BTreeSet::from([frame.to_string()]);
        let mut at = frame;
        while let Some((parent, _)) = self.edges.get(at) {
            chain.push(parent.clone());
            if !seen.insert(parent.clone()) {
                // Keep only the cycle itself in the message.
                let start = chain.iter().position(|f| f == parent).unwrap_or(0);
                return Err(LookupError::Loop(chain.split_off(start)));
            }
            at = parent;
        }
        Ok(chain)
    }

    /// Checks, for all times at once, that `frame` can be placed in `fixed`:
    /// both are named, no loop, one tree. Returns the chain's edges (child
    /// frames) from `frame` and from `fixed` up to the common ancestor.
    pub fn chain(
        &self,
        fixed: &str,
        frame: &str,
    ) -> Result<(Vec<String>, Vec<String>), LookupError> {
        for f in [fixed, frame] {
            if !self.knows(f) {
                return Err(LookupError::UnknownFrame(f.to_string()));
            }
        }
        let up_frame = self.ancestry(frame)?;
        let up_fixed = self.ancestry(fixed)?;
        let Some(i) = up_frame.iter().position(|f| up_fixed.contains(f)) else {
            return Err(LookupError::NotConnected {
                frame: frame.to_string(),
                frame_root: up_frame.last().cloned().unwrap_or_default(),
                fixed: fixed.to_string(),
                fixed_root: up_fixed.last().cloned().unwrap_or_default(),
            });
        };
        let common = &up_frame[i];
        let j = up_fixed.iter().position(|f| f == common).unwrap_or(0);
        Ok((up_frame[..i].to_vec(), up_fixed[..j].to_vec()))
    }

    /// The transform from the edge `child` -> its parent at `time_ns`.
    fn edge_at(&self, child: &str, time_ns: i64) -> Result<Rigid, LookupError> {
        let Some((parent, edge)) = self.edges.get(child) else {
            return Err(LookupError::UnknownFrame(child.to_string()));
        };
        match edge {
            Edge::Static(r) => Ok(*r),
            Edge::Dynamic(s) => {
                let (first, last) = match (s.first(), s.last()) {
                    (Some(f), Some(l)) => (f.0, l.0),
                    _ => return Err(LookupError::UnknownFrame(child.to_string())),
                };
                if time_ns < first || time_ns > last {
                    return Err(LookupError::OutsideSpan {
                        time_ns,
                        parent: parent.clone(),
                        child: child.to_string(),
                        first_ns: first,
                        last_ns: last,
                    });
                }
                let k = s.partition_point(|x| x.0 < time_ns);
                let (tb, b) = s[k];
                if tb == time_ns || k == 0 {
                    return Ok(b);
                }
                let (ta, a) = s[k - 1];
                Ok(a.interpolate(&b, (time_ns - ta) as f64 / (tb - ta) as f64))
            }
        }
    }

    /// The transform from `frame` to the common ancestor along `edges`.
    fn up(&self, edges: &[String], time_ns: i64) -> Result<Rigid, LookupError> {
        let mut acc = Rigid::IDENTITY;
        for child in edges {
            acc = self.edge_at(child, time_ns)?.then_parent(&acc);
        }
        Ok(acc)
    }

    /// The 3-D transform `frame` -> `fixed` at `time_ns`.
    pub fn lookup(&self, fixed: &str, frame: &str, time_ns: i64) -> Result<Rigid, LookupError> {
        let (from_frame, from_fixed) = self.chain(fixed, frame)?;
        let a = self.up(&from_frame, time_ns)?;
        let b = self.up(&from_fixed, time_ns)?;
        Ok(b.inverse().then_parent(&a))
    }

    /// The planar pose of `frame` in `fixed` at `time_ns`.
    pub fn pose2(&self, fixed: &str, frame: &str, time_ns: i64) -> Result<Pose2, LookupError> {
        let r = self.lookup(fixed, frame, time_ns)?;
        let (x, y, yaw) = r
            .planar()
            .ok_or_else(|| LookupError::Vertical(frame.to_string()))?;
        Ok(Pose2 { x, y, yaw })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::Header;

    fn ts(ns: i64, parent: &str, child: &str, x: f64, y: f64, yaw: f64) -> TransformStamped {
        TransformStamped {
            header: Header {
                stamp_ns: ns,
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: Transform {
                translation: [x, y, 0.0],
                rotation: [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()],
            },
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn composes_static_and_interpolated_dynamic_edges() {
        let mut tf = TfBuffer::new();
        // The sonar sits 0.1 m ahead of base_link, looking left.
        tf.add(
            &ts(
                0,
                "base_link",
                "sonar",
                0.1,
                0.0,
                std::f64::consts::FRAC_PI_2,
            ),
            true,
        )
        .unwrap();
        tf.add(&ts(0, "odom", "base_link", 0.0, 0.0, 0.0), false)
            .unwrap();
        tf.add(&ts(2_000, "odom", "base_link", 2.0, 0.0, 1.0), false)
            .unwrap();
        tf.finish();
        let p = tf.pose2("odom", "sonar", 1_000).unwrap();
        // Halfway: base at (1, 0) with yaw 0.5; sonar 0.1 m along it.
        assert!(close(p.x, 1.0 + 0.1 * 0.5f64.cos()), "{p:?}");
        assert!(close(p.y, 0.1 * 0.5f64.sin()), "{p:?}");
        assert!(close(p.yaw, 0.5 + std::f64::consts::FRAC_PI_2), "{p:?}");
        // The ends are inside the span, beyond them is not.
        assert!(tf.pose2("odom", "sonar", 2_000).is_ok());
        assert!(matches!(
            tf.pose2("odom", "sonar", 2_001),
            Err(LookupError::OutsideSpan { .. })
        ));
        assert!(matches!(
            tf.pose2("odom", "sonar", -1),
            Err(LookupError::OutsideSpan { .. })
        ));
    }

    #[test]
    fn yaw_interpolates_the_short_way_round() {
        let mut tf = TfBuffer::new();
        tf.add(&ts(0, "odom", "b", 0.0, 0.0, 3.0), false).unwrap();
        tf.add(&ts(10, "odom", "b", 0.0, 0.0, -3.0), false).unwrap();
        tf.finish();
        let p = tf.pose2("odom", "b", 5).unwrap();
        // Through pi, not through 0.
        assert!(close(p.yaw.abs(), std::f64::consts::PI), "{p:?}");
    }

    #[test]
    fn fixed_frame_below_a_common_root() {
        let mut tf = TfBuffer::new();
        tf.add(&ts(0, "map", "odom", 1.0, 0.0, 0.0), true).unwrap();
        tf.add(&ts(0, "map", "s", 1.0, 2.0, 0.3), true).unwrap();
        tf.finish();
        let p = tf.pose2("odom", "s", 0).unwrap();
        assert!(
            close(p.x, 0.0) && close(p.y, 2.0) && close(p.yaw, 0.3),
            "{p:?}"
        );
    }

    #[test]
    fn loops_unknown_frames_and_separate_trees_are_errors() {
        let mut tf = TfBuffer::new();
        tf.add(&ts(0, "odom", "a", 0.0, 0.0, 0.0), true).unwrap();
        tf.add(&ts(0, "a", "b", 0.0, 0.0, 0.0), true).unwrap();
        tf.add(&ts(0, "b", "odom", 0.0, 0.0, 0.0), true).unwrap();
        tf.add(&ts(0, "x", "y", 0.0, 0.0, 0.0), true).unwrap();
        tf.finish();
        assert!(matches!(
            tf.pose2("odom", "b", 0),
            Err(LookupError::Loop(_))
        ));
        assert_eq!(
            tf.pose2("x", "nowhere", 0),
            Err(LookupError::UnknownFrame("nowhere".into()))
        );
        let mut t2 = TfBuffer::new();
        t2.add(&ts(0, "odom", "a", 0.0, 0.0, 0.0), true).unwrap();
        t2.add(&ts(0, "x", "y", 0.0, 0.0, 0.0), true).unwrap();
        assert!(matches!(
            t2.pose2("odom", "y", 0),
            Err(LookupError::NotConnected { .. })
        ));
    }

    #[test]
    fn bad_transforms_are_rejected() {
        let mut tf = TfBuffer::new();
        let mut t = ts(0, "odom", "b", 0.0, 0.0, 0.0);
        t.transform.rotation = [0.0; 4];
        assert_eq!(tf.add(&t, false), Err(Rejected::BadTransform));
        t.transform.rotation = [0.0, 0.0, 0.0, 1.0];
        t.transform.translation[0] = f64::NAN;
        assert_eq!(tf.add(&t, false), Err(Rejected::BadTransform));
        assert_eq!(
            tf.add(&ts(0, "b", "b", 0.0, 0.0, 0.0), false),
            Err(Rejected::BadFrames)
        );
        tf.add(&ts(0, "odom", "b", 0.0, 0.0, 0.0), false).unwrap();
        assert_eq!(
            tf.add(&ts(0, "map", "b", 0.0, 0.0, 0.0), false),
            Err(Rejected::SecondParent("odom".into()))
        );
        assert_eq!(
            tf.add(&ts(0, "odom", "b", 0.0, 0.0, 0.0), true),
            Err(Rejected::StaticAndDynamic)
        );
    }
}
