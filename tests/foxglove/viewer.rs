//! A Foxglove WebSocket viewer for the tests: connect offering a subprotocol, read the
//! server's JSON messages and message-data frames, and judge what a live view sends.

use mbot_record::codec;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

pub type Viewer = WebSocket<TcpStream>;

/// Connects offering `subprotocol`, retrying while the daemon starts.
pub fn connect(port: u16, subprotocol: &str) -> Result<Viewer, tungstenite::Error> {
    let t0 = Instant::now();
    let stream = loop {
        match TcpStream::connect(("127.0.0.1", port)) {
            Ok(s) => break s,
            Err(e) if t0.elapsed() > Duration::from_secs(20) => panic!("no live view: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    };
    // The server answers the handshake at its next round (a tenth of a second when idle).
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut request = format!("ws://127.0.0.1:{port}/")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", subprotocol.parse().unwrap());
    let (ws, response) = tungstenite::client(request, stream).map_err(|e| match e {
        tungstenite::HandshakeError::Failure(e) => e,
        tungstenite::HandshakeError::Interrupted(_) => unreachable!("blocking socket"),
    })?;
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    assert_eq!(
        response.headers()["sec-websocket-protocol"],
        subprotocol,
        "the server answers with the subprotocol offered"
    );
    Ok(ws)
}

/// One thing the server sent.
#[derive(Debug)]
pub enum Received {
    Json(Value),
    /// A message-data frame: subscription id, log time, payload as JSON.
    Data(u32, u64, Value),
}

/// The next message within `within`, if any.
pub fn receive(ws: &mut Viewer, within: Duration) -> Option<Received> {
    let t0 = Instant::now();
    while t0.elapsed() < within {
        match ws.read() {
            Ok(Message::Text(t)) => {
                return Some(Received::Json(serde_json::from_str(t.as_str()).unwrap()))
            }
            Ok(Message::Binary(b)) => {
                assert!(b.len() >= 13, "a message-data frame has a 13-byte header");
                assert_eq!(b[0], 0x01, "opcode of message data");
                let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
                let payload = serde_json::from_slice(&b[13..]).expect("a JSON payload");
                return Some(Received::Data(id, log_time, payload));
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("viewer lost its connection: {e}"),
        }
    }
    None
}

pub fn send(ws: &mut Viewer, v: Value) {
    ws.send(Message::text(v.to_string())).unwrap();
}

/// Per subscription id, the (log time, payload) of each message-data frame.
pub type BySubscription = HashMap<u32, Vec<(u64, Value)>>;

/// Message-data frames per subscription id over `within`; status messages aside.
pub fn collect(ws: &mut Viewer, within: Duration) -> (BySubscription, Vec<Value>) {
    let mut data = BySubscription::new();
    let mut other = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < within {
        match receive(ws, within.saturating_sub(t0.elapsed())) {
            Some(Received::Data(id, t, v)) => data.entry(id).or_default().push((t, v)),
            Some(Received::Json(v)) => other.push(v),
            None => break,
        }
    }
    (data, other)
}

pub fn channel_ids(advertise: &Value) -> HashMap<String, u64> {
    advertise["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["topic"].as_str().unwrap().to_string(),
                c["id"].as_u64().unwrap(),
            )
        })
        .collect()
}

pub fn assert_plausible_scan(scan: &Value) {
    assert_eq!(scan["frame_id"], "base_link");
    let ranges = scan["ranges"].as_array().unwrap();
    assert_eq!(ranges.len(), 360, "the simulated LIDAR's 360 beams");
    let hits: Vec<f64> = ranges.iter().filter_map(Value::as_f64).collect();
    // The obstacles world is walled in: nearly every beam hits within the LIDAR's 12 m.
    assert!(hits.len() > 300, "{} beams with a range", hits.len());
    assert!(hits.iter().all(|&r| (0.0..=12.5).contains(&r)), "{hits:?}");
    let sweep = scan["end_angle"].as_f64().unwrap() - scan["start_angle"].as_f64().unwrap();
    let full = 359.0_f64.to_radians();
    assert!(
        (sweep - full).abs() < 0.05,
        "a scan sweeps a full turn: {sweep}"
    );
    assert_eq!(scan["intensities"].as_array().unwrap().len(), 360);
}

pub fn assert_plausible_pose(pose: &Value) {
    assert_eq!(pose["frame_id"], "map");
    let p = &pose["pose"]["position"];
    let q = &pose["pose"]["orientation"];
    let (x, y) = (p["x"].as_f64().unwrap(), p["y"].as_f64().unwrap());
    assert!(x.abs() < 5.0 && y.abs() < 5.0, "inside the arena: {p}");
    assert_eq!((q["x"].as_f64(), q["y"].as_f64()), (Some(0.0), Some(0.0)));
    let (z, w) = (q["z"].as_f64().unwrap(), q["w"].as_f64().unwrap());
    assert!(
        (z * z + w * w - 1.0).abs() < 1e-9,
        "a unit quaternion about z: {q}"
    );
}

pub fn assert_plausible_map(map: &Value) {
    assert_eq!(map["frame_id"], "map");
    let columns = map["column_count"].as_u64().unwrap();
    assert!(columns > 0);
    let cell = map["cell_size"]["x"].as_f64().unwrap();
    assert!(cell > 0.0 && cell <= 0.2, "cell size {cell} m");
    assert_eq!(map["row_stride"].as_u64(), Some(columns));
    assert_eq!(map["cell_stride"], 1);
    assert_eq!(
        map["fields"],
        json!([{ "name": "log_odds", "offset": 0, "type": 2 }])
    );
    let data = map["data"].as_str().unwrap();
    assert!(data.len().is_multiple_of(4), "padded base64");
    let padding = data.bytes().rev().take_while(|&b| b == b'=').count();
    let cells = data.len() / 4 * 3 - padding;
    assert!(
        cells > 0 && (cells as u64).is_multiple_of(columns),
        "{cells} cells in rows of {columns}"
    );
}

/// The channels of an `advertise`: every topic and `/tf`, JSON in the recorder's schemas,
/// byte for byte, Foxglove's where one fits. Returns the channel ids by topic.
pub fn assert_advertised_like_the_recorder(advertise: &Value) -> HashMap<String, u64> {
    assert_eq!(advertise["op"], "advertise");
    let channels = advertise["channels"].as_array().unwrap();
    assert_eq!(channels.len(), codec::ALL.len() + 1, "every topic and /tf");
    for c in channels {
        assert_eq!(c["encoding"], "json", "{c}");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{c}");
    }
    // The recorder's schemas, byte for byte.
    for codec in codec::ALL {
        let c = channels
            .iter()
            .find(|c| c["topic"] == codec.json_topic())
            .unwrap_or_else(|| panic!("{} advertised", codec.json_topic()));
        let (schema_name, schema) = (codec.json_schema)();
        assert_eq!(c["schemaName"], schema_name);
        assert_eq!(c["schema"], schema.to_string());
    }
    let schema_of = |topic: &str| {
        channels.iter().find(|c| c["topic"] == topic).unwrap()["schemaName"]
            .as_str()
            .unwrap()
            .to_string()
    };
    assert_eq!(schema_of("/scan"), "foxglove.LaserScan");
    for topic in ["/pose", "/odometry", "/true_pose", "/goal"] {
        assert_eq!(schema_of(topic), "foxglove.PoseInFrame");
    }
    assert_eq!(schema_of("/map"), "foxglove.Grid");
    assert_eq!(schema_of("/tf"), "foxglove.FrameTransform");
    assert_eq!(schema_of("/executor_stats"), "mbot.ExecutorStats");
    assert_eq!(schema_of("/path"), "mbot.Path");

    channel_ids(advertise)
}
