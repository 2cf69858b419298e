//! The live view inside one process (the bus's local transport): a real WebSocket client on
//! the loopback subscribes and is paced, a state subscribed to late arrives at once, a
//! viewer that reads nothing loses messages without holding up another, and the limits on
//! viewers and addresses hold.

use mbot_live::{LiveConfig, LiveView};
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::clock::monotonic_ns;
use mbot_runtime::msg::{Message as Payload, Pose2D};
use mbot_runtime::{topics, Topic};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

fn robot(tag: &str) -> String {
    format!("lv{}-{tag}", std::process::id())
}

fn config() -> LiveConfig {
    let mut c = LiveConfig::new("127.0.0.1:0".parse().unwrap());
    c.transport = Transport::Local;
    c
}

type Viewer = WebSocket<TcpStream>;

/// Connects and reads `serverInfo` and `advertise`; returns the channel ids by topic.
fn connect(addr: SocketAddr) -> Result<(Viewer, HashMap<String, u64>), tungstenite::Error> {
    let stream = TcpStream::connect(addr).unwrap();
    // The server answers the handshake at its next round (a tenth of a second when idle).
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut request = format!("ws://{addr}/").into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    let (mut ws, _) = tungstenite::client(request, stream).map_err(|e| match e {
        tungstenite::HandshakeError::Failure(e) => e,
        tungstenite::HandshakeError::Interrupted(_) => unreachable!("blocking socket"),
    })?;
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let mut ids = HashMap::new();
    let t0 = Instant::now();
    while ids.is_empty() && t0.elapsed() < Duration::from_secs(5) {
        if let Ok(Message::Text(t)) = ws.read() {
            let v: Value = serde_json::from_str(t.as_str()).unwrap();
            for c in v["channels"].as_array().into_iter().flatten() {
                let topic = c["topic"].as_str().unwrap().to_string();
                ids.insert(topic, c["id"].as_u64().unwrap());
            }
        }
    }
    assert!(!ids.is_empty(), "no advertise");
    Ok((ws, ids))
}

fn subscribe(ws: &mut Viewer, subscriptions: &[(u32, u64)]) {
    let list: Vec<Value> = subscriptions
        .iter()
        .map(|(id, channel)| json!({ "id": id, "channelId": channel }))
        .collect();
    let msg = json!({ "op": "subscribe", "subscriptions": list });
    ws.send(Message::text(msg.to_string())).unwrap();
}

/// Message-data payloads per subscription id over `within`.
fn collect(ws: &mut Viewer, within: Duration) -> HashMap<u32, Vec<Value>> {
    let mut out: HashMap<u32, Vec<Value>> = HashMap::new();
    let t0 = Instant::now();
    while t0.elapsed() < within {
        match ws.read() {
            Ok(Message::Binary(b)) => {
                assert_eq!(b[0], 0x01, "message data");
                let id = u32::from_le_bytes(b[1..5].try_into().unwrap());
                out.entry(id)
                    .or_default()
                    .push(serde_json::from_slice(&b[13..]).unwrap());
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(_)) => {}
            Err(e) => panic!("viewer lost its connection: {e}"),
        }
    }
    out
}

/// Publishes on `topic` every `period` from a thread of its own, `fill` writing sample n,
/// until stopped; the thread returns how many it published.
struct Background {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<u64>,
}

impl Background {
    fn publish<T: Payload>(
        robot: &str,
        topic: Topic<T>,
        period: Duration,
        fill: impl Fn(&mut T, u64) + Send + 'static,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let stopping = stop.clone();
        let robot = robot.to_string();
        let thread = std::thread::spawn(move || {
            let bus = Bus::new(Transport::Local, &robot, "publisher").unwrap();
            let publisher = bus.publisher(topic).unwrap();
            let mut n = 0;
            while !stopping.load(Ordering::Acquire) {
                publisher.publish_with(|slot| fill(slot, n)).unwrap();
                n += 1;
                std::thread::sleep(period);
            }
            n
        });
        Self { stop, thread }
    }

    fn stop(self) -> u64 {
        self.stop.store(true, Ordering::Release);
        self.thread.join().unwrap()
    }
}

#[test]
fn streams_are_paced_and_a_late_subscriber_gets_the_newest_goal_at_once() {
    let name = robot("pace");
    let view = LiveView::start(&name, config()).unwrap();
    let addr = view.local_addr();
    assert_ne!(addr.port(), 0, "the port the kernel chose");

    let bus = Bus::new(Transport::Local, &name, "test").unwrap();
    let goal = bus.publisher(topics::GOAL).unwrap();
    goal.publish(&Pose2D {
        stamp_ns: monotonic_ns(),
        x_m: 1.5,
        y_m: -0.5,
        ..Pose2D::default()
    })
    .unwrap();
    let odometry = Background::publish(
        &name,
        topics::ODOMETRY,
        Duration::from_millis(10),
        |p, n| {
            *p = Pose2D {
                stamp_ns: monotonic_ns(),
                x_m: n as f64 * 1e-3,
                ..Pose2D::default()
            };
        },
    );

    let (mut first, ids) = connect(addr).unwrap();
    subscribe(&mut first, &[(1, ids["/goal"]), (2, ids["/odometry"])]);
    let window = Duration::from_secs(2);
    let got = collect(&mut first, window);
    // The goal was published once, before anyone watched: its history gives it once.
    assert_eq!(got[&1].len(), 1);
    let goal_json = &got[&1][0];
    assert_eq!(goal_json["pose"]["position"]["x"], 1.5);
    assert_eq!(goal_json["frame_id"], "map");
    // Odometry at 100 Hz is sent at 20 Hz at most, the newest sample each time.
    let xs: Vec<f64> = got[&2]
        .iter()
        .map(|p| p["pose"]["position"]["x"].as_f64().unwrap())
        .collect();
    assert!((25..=42).contains(&xs.len()), "{} in {window:?}", xs.len());
    // Each a newer sample, on average several published ones apart (5 at 100 Hz).
    assert!(xs.windows(2).all(|w| w[1] > w[0]), "{xs:?}");
    let mean_step = (xs[xs.len() - 1] - xs[0]) / (xs.len() - 1) as f64;
    assert!(mean_step >= 0.003, "skips to the newest: {xs:?}");

    // A second viewer subscribes while nothing new is published: the newest goal at once.
    let (mut second, ids) = connect(addr).unwrap();
    subscribe(&mut second, &[(9, ids["/goal"])]);
    let got_late = collect(&mut second, Duration::from_millis(500));
    assert_eq!(got_late.get(&9).map(Vec::len), Some(1));
    assert_eq!(&got_late[&9][0], goal_json);

    let published = odometry.stop();
    assert!(published > 100, "{published}");
    drop((first, second));
    let stats = view.stop();
    assert_eq!(stats.viewers, 2);
    assert_eq!(stats.messages_dropped, 0);
    // serverInfo and advertise for each viewer, the goal twice, the odometry.
    assert!(stats.messages_sent >= 4 + 2 + 25, "{stats:?}");
}

#[test]
fn a_viewer_that_reads_nothing_loses_maps_and_the_other_gets_them() {
    let name = robot("slow");
    let config = config();
    let view = LiveView::start(&name, config).unwrap();
    let addr = view.local_addr();

    // A map of 1280 x 1280 cells in 400 tiles, sent at 500 Hz: the whole map (about 2 MB
    // of JSON) changes every 0.8 s, and the live view sends it each time.
    let maps = Background::publish(&name, topics::MAP, Duration::from_millis(2), |m, n| {
        m.stamp_ns = monotonic_ns();
        m.width = 1280;
        m.height = 1280;
        m.tile_x = (n % 20) as i32;
        m.tile_y = (n / 20 % 20) as i32;
        m.resolution_m = 0.05;
        // Each round of the 400 tiles with new values, so the map keeps changing.
        m.cells.fill((n / 400 % 100) as i8);
    });

    let (mut stuck, ids) = connect(addr).unwrap();
    subscribe(&mut stuck, &[(1, ids["/map"])]);
    let (mut reader, _) = connect(addr).unwrap();
    subscribe(&mut reader, &[(1, ids["/map"])]);
    let got = collect(&mut reader, Duration::from_secs(4));
    let received = got.get(&1).map_or(0, Vec::len);
    // Nothing waits for the stuck viewer (its 4 MiB fill with two maps): the reader gets
    // each map, from the first whole one (at 0.8 s) on.
    assert!(received >= 3, "{received} maps in 4 s");
    assert_eq!(got[&1].last().unwrap()["column_count"], 1280);

    maps.stop();
    drop((stuck, reader));
    let stats = view.stop();
    assert!(
        stats.messages_dropped > 0,
        "the stuck viewer's buffer filled: {stats:?}"
    );
}

#[test]
fn viewers_beyond_the_limit_are_turned_away() {
    let name = robot("many");
    let mut config = config();
    config.max_clients = 1;
    let view = LiveView::start(&name, config).unwrap();
    let (first, _) = connect(view.local_addr()).unwrap();
    assert!(
        connect(view.local_addr()).is_err(),
        "a second viewer is refused"
    );
    drop(first);
    let stats = view.stop();
    assert_eq!((stats.viewers, stats.turned_away), (1, 1));
}

#[test]
fn a_taken_address_is_refused_at_start() {
    let first = LiveView::start(&robot("taken"), config()).unwrap();
    let mut second = config();
    second.addr = first.local_addr();
    let err = LiveView::start(&robot("taken2"), second)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains(&first.local_addr().to_string()) && err.contains("already in use"),
        "{err}"
    );
}
