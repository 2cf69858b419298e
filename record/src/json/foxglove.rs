//! Foxglove's well-known schemas for the topics they fit: `foxglove.LaserScan` (scan),
//! `foxglove.PoseInFrame` (the Pose2D topics), `foxglove.Grid` (the occupancy map) and
//! `foxglove.FrameTransform` (map -> base_link, from the `pose` topic). The schemas are
//! Foxglove's JSON schemas, written out here with the fields we fill.

use super::{base64, nums, object, prop, time, time_schema, Recordable};
use mbot_runtime::msg::{LidarScan, MapTile, Pose2D, MAX_SCAN_BEAMS, TILE_SIDE};
use serde_json::{json, Value};

/// The world frame every pose and the map are in. Odometry is drawn in it too: it starts
/// where the robot starts and drifts from the truth, there is no separate `odom` frame.
pub const MAP_FRAME: &str = "map";
/// The robot's frame, in which the scan's beams are.
pub const ROBOT_FRAME: &str = "base_link";

fn vector3_schema(description: &str) -> Value {
    object(
        "foxglove.Vector3",
        description,
        vec![
            ("x", prop("number", "x coordinate length")),
            ("y", prop("number", "y coordinate length")),
            ("z", prop("number", "z coordinate length")),
        ],
    )
}

fn quaternion_schema(description: &str) -> Value {
    object(
        "foxglove.Quaternion",
        description,
        vec![
            ("x", prop("number", "x value")),
            ("y", prop("number", "y value")),
            ("z", prop("number", "z value")),
            ("w", prop("number", "w value")),
        ],
    )
}

fn pose_schema(description: &str) -> Value {
    object(
        "foxglove.Pose",
        description,
        vec![
            (
                "position",
                vector3_schema("Point denoting position in 3D space"),
            ),
            (
                "orientation",
                quaternion_schema("Quaternion denoting orientation in 3D space"),
            ),
        ],
    )
}

/// A planar pose as Foxglove's: z = 0, the heading as a rotation about z.
fn pose(x: f64, y: f64, theta: f64) -> Value {
    let (s, c) = (theta * 0.5).sin_cos();
    json!({
        "position": { "x": x, "y": y, "z": 0.0 },
        "orientation": { "x": 0.0, "y": 0.0, "z": s, "w": c },
    })
}

/// First and last beam angle, the last unwrapped along the sweep: our angles are wrapped to
/// (-pi, pi], and a full turn from 0 would otherwise end just below 0, as if the scan had
/// swept nothing.
pub fn sweep(angles: &[f32]) -> (f64, f64) {
    let Some(&first) = angles.first() else {
        return (0.0, 0.0);
    };
    let start = f64::from(first);
    let end = angles.windows(2).fold(start, |end, w| {
        end + mbot_runtime::geometry::wrap_angle(f64::from(w[1]) - f64::from(w[0]))
    });
    (start, end)
}

/// `foxglove.LaserScan`. It assumes beams at equally spaced angles from `start_angle` to
/// `end_angle`; ours carry an angle (and a time) per beam, which need not be evenly spaced (a
/// real RPLidar's are not quite). The first and last angles are written and the beams drawn
/// evenly between them; the exact angles and times are in the raw channel.
impl Recordable for LidarScan {
    fn json_schema() -> (&'static str, Value) {
        let schema = object(
            "foxglove.LaserScan",
            "A single scan from a planar laser range-finder",
            vec![
                ("timestamp", time_schema("Timestamp of scan")),
                ("frame_id", prop("string", "Frame of reference")),
                ("pose", pose_schema("Origin of scan relative to frame of reference; points are positioned in the x-y plane relative to this origin; angles are interpreted as counterclockwise rotations around the z axis with 0 rad being in the +x direction")),
                ("start_angle", prop("number", "Bearing of first point, in radians")),
                ("end_angle", prop("number", "Bearing of last point, in radians")),
                ("ranges", super::array_prop(json!({ "type": "number" }), "Distance of detections from origin; assumed to be at equally-spaced angles between `start_angle` and `end_angle`")),
                ("intensities", super::array_prop(json!({ "type": "number" }), "Intensity of detections")),
            ],
        );
        ("foxglove.LaserScan", schema)
    }

    fn to_json(&self) -> Value {
        let n = (self.beam_count as usize).min(MAX_SCAN_BEAMS);
        let (start, end) = sweep(&self.angle_rad[..n]);
        json!({
            "timestamp": time(self.stamp_ns),
            "frame_id": ROBOT_FRAME,
            "pose": pose(0.0, 0.0, 0.0),
            "start_angle": start,
            "end_angle": end,
            "ranges": nums(&self.range_m[..n]),
            "intensities": nums(&self.intensity[..n]),
        })
    }
}

/// `foxglove.PoseInFrame`, in the map frame.
impl Recordable for Pose2D {
    fn json_schema() -> (&'static str, Value) {
        let schema = object(
            "foxglove.PoseInFrame",
            "A timestamped pose for an object or reference frame in 3D space",
            vec![
                ("timestamp", time_schema("Timestamp of pose")),
                (
                    "frame_id",
                    prop(
                        "string",
                        "Frame of reference for pose position and orientation",
                    ),
                ),
                ("pose", pose_schema("Pose in 3D space")),
            ],
        );
        ("foxglove.PoseInFrame", schema)
    }

    fn to_json(&self) -> Value {
        json!({
            "timestamp": time(self.stamp_ns),
            "frame_id": MAP_FRAME,
            "pose": pose(self.x_m, self.y_m, self.theta_rad),
        })
    }

    fn frame_transform(&self) -> Option<Value> {
        Some(frame_transform(self))
    }
}

/// The `foxglove.FrameTransform` schema (name and JSON schema).
pub fn frame_transform_schema() -> (&'static str, Value) {
    let transform = object(
        "foxglove.Transform",
        "Transform from parent frame to child frame",
        vec![
            ("timestamp", time_schema("Transform time")),
            (
                "translation",
                vector3_schema("Translation component of the transform"),
            ),
            (
                "rotation",
                quaternion_schema("Rotation component of the transform"),
            ),
        ],
    );
    let schema = object(
        "foxglove.FrameTransform",
        "A transform between two named coordinate frames in 3D space",
        vec![
            ("timestamp", time_schema("Timestamp of transform")),
            (
                "parent_frame_id",
                prop("string", "Name of the parent frame"),
            ),
            ("child_frame_id", prop("string", "Name of the child frame")),
            ("transform", transform),
        ],
    );
    ("foxglove.FrameTransform", schema)
}

/// map -> base_link at the pose: what places the scan (in base_link) on the map.
pub fn frame_transform(p: &Pose2D) -> Value {
    let pose = pose(p.x_m, p.y_m, p.theta_rad);
    json!({
        "timestamp": time(p.stamp_ns),
        "parent_frame_id": MAP_FRAME,
        "child_frame_id": ROBOT_FRAME,
        "transform": {
            "timestamp": time(p.stamp_ns),
            "translation": pose["position"],
            "rotation": pose["orientation"],
        },
    })
}

/// Foxglove's `NumericType` INT8: our cells are signed log-odds.
const INT8: u32 = 2;

/// `foxglove.Grid`: one tile's log-odds cells (> 0 occupied, 0 unknown, < 0 free) as one
/// INT8 field `log_odds`, row-major with y = 0 first, the grid's corner at the tile's.
impl Recordable for MapTile {
    fn json_schema() -> (&'static str, Value) {
        let field = object(
            "foxglove.PackedElementField",
            "A field present within each element in a byte array of packed elements.",
            vec![
                ("name", prop("string", "Name of the field")),
                ("offset", prop("integer", "Byte offset from start of data buffer")),
                ("type", prop("integer", "Type of data in the field (foxglove.NumericType: 2 is INT8). Integers are stored using little-endian byte order.")),
            ],
        );
        let cell_size = object(
            "foxglove.Vector2",
            "Size of single grid cell along x and y axes, relative to `pose`",
            vec![
                ("x", prop("number", "x coordinate length")),
                ("y", prop("number", "y coordinate length")),
            ],
        );
        let mut data = prop(
            "string",
            "Grid cell data, interpreted using `fields`, in row-major (y-major) order",
        );
        data["contentEncoding"] = json!("base64");
        let schema = object(
            "foxglove.Grid",
            "A 2D grid of data",
            vec![
                ("timestamp", time_schema("Timestamp of grid")),
                ("frame_id", prop("string", "Frame of reference")),
                ("pose", pose_schema("Origin of grid's corner relative to frame of reference; grid is positioned in the x-y plane relative to this origin")),
                ("column_count", prop("integer", "Number of grid columns")),
                ("cell_size", cell_size),
                ("row_stride", prop("integer", "Number of bytes between rows in `data`")),
                ("cell_stride", prop("integer", "Number of bytes between cells within a row in `data`")),
                ("fields", super::array_prop(field, "Fields in `data`")),
                ("data", data),
            ],
        );
        ("foxglove.Grid", schema)
    }

    fn to_json(&self) -> Value {
        let res = f64::from(self.resolution_m);
        let side = TILE_SIDE as f64 * res;
        let corner = |anchor: f32, tile: i32| f64::from(anchor) + f64::from(tile) * side;
        let origin = [
            corner(self.anchor_x_m, self.tile_x),
            corner(self.anchor_y_m, self.tile_y),
        ];
        grid_json(self.stamp_ns, origin, res, TILE_SIDE, &self.cells)
    }
}

/// A `foxglove.Grid` of log-odds `cells` (row-major, y first, rows of `columns`), its first
/// cell's corner at `origin_m`: one tile, or a whole map put together from its tiles.
pub fn grid_json(
    stamp_ns: u64,
    origin_m: [f64; 2],
    resolution_m: f64,
    columns: usize,
    cells: &[i8],
) -> Value {
    let bytes: Vec<u8> = cells.iter().map(|&c| c as u8).collect();
    json!({
        "timestamp": time(stamp_ns),
        "frame_id": MAP_FRAME,
        "pose": pose(origin_m[0], origin_m[1], 0.0),
        "column_count": columns,
        "cell_size": { "x": resolution_m, "y": resolution_m },
        "row_stride": columns,
        "cell_stride": 1,
        "fields": [{ "name": "log_odds", "offset": 0, "type": INT8 }],
        "data": base64(&bytes),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    #[test]
    fn a_full_turn_wrapped_to_minus_pi_pi_sweeps_a_full_turn() {
        let angles: Vec<f32> = (0..360)
            .map(|i| {
                let a = i as f32 * PI / 180.0;
                if a > PI {
                    a - 2.0 * PI
                } else {
                    a
                }
            })
            .collect();
        let (start, end) = sweep(&angles);
        assert_eq!(start, 0.0);
        assert!((end - 359.0_f64.to_radians()).abs() < 1e-5, "{end}");
        // A clockwise sweep stays clockwise.
        let (s, e) = sweep(&[0.5, 0.0, -0.5]);
        assert!((s - 0.5).abs() < 1e-9 && (e + 0.5).abs() < 1e-6);
        assert_eq!(sweep(&[]), (0.0, 0.0));
    }

    #[test]
    fn a_pose_is_a_rotation_about_z_and_the_transform_is_map_to_base_link() {
        let p = Pose2D {
            stamp_ns: 1_500_000_000,
            x_m: 1.0,
            y_m: 2.0,
            theta_rad: std::f64::consts::FRAC_PI_2,
            utime_ref_ns: 0,
        };
        let j = p.to_json();
        assert_eq!(j["frame_id"], MAP_FRAME);
        assert_eq!(j["timestamp"], json!({ "sec": 1, "nsec": 500_000_000 }));
        let w = j["pose"]["orientation"]["w"].as_f64().unwrap();
        assert!((w - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        let t = frame_transform(&p);
        assert_eq!(t["child_frame_id"], ROBOT_FRAME);
        assert_eq!(t["transform"]["translation"]["y"], 2.0);
    }
}
