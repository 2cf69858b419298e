//! The server's side of the Foxglove WebSocket protocol (`foxglove.websocket.v1`): the JSON
//! text messages it sends and reads, and the binary frame that carries one message.

use serde::Deserialize;
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// The protocol's subprotocol name, what the Foxglove app and its forks offer.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// The same protocol under the name Foxglove's SDK gives it; newer clients offer only this.
pub const SDK_SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// Opcode of a server's binary message-data frame.
pub const MESSAGE_DATA: u8 = 0x01;
/// Bytes before the payload in a message-data frame: opcode, subscription id, log time.
pub const MESSAGE_DATA_HEADER: usize = 1 + 4 + 8;

/// The subprotocol to answer with, among the comma-separated lists a client offers:
/// `foxglove.websocket.v1` where offered, else `foxglove.sdk.v1`, else none.
pub fn choose_subprotocol<'a>(offered: impl IntoIterator<Item = &'a str>) -> Option<&'static str> {
    let mut sdk = false;
    for name in offered.into_iter().flat_map(|list| list.split(',')) {
        match name.trim() {
            SUBPROTOCOL => return Some(SUBPROTOCOL),
            SDK_SUBPROTOCOL => sdk = true,
            _ => {}
        }
    }
    sdk.then_some(SDK_SUBPROTOCOL)
}

/// One advertised channel: a topic with its encoding and schema.
#[derive(Debug, Clone)]
pub struct Channel {
    pub id: u32,
    pub topic: String,
    pub schema_name: &'static str,
    /// The JSON schema, serialized.
    pub schema: String,
}

/// `serverInfo`, the first message a client receives. No capabilities: the server only
/// publishes.
pub fn server_info(name: &str, session_id: &str, metadata: &BTreeMap<String, String>) -> String {
    json!({
        "op": "serverInfo",
        "name": name,
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": metadata,
        "sessionId": session_id,
    })
    .to_string()
}

/// `advertise` with every channel: each JSON-encoded, its schema a JSON schema.
pub fn advertise(channels: &[Channel]) -> String {
    let list: Vec<Value> = channels
        .iter()
        .map(|c| {
            json!({
                "id": c.id,
                "topic": c.topic,
                "encoding": mbot_record::json::JSON_ENCODING,
                "schemaName": c.schema_name,
                "schema": c.schema,
                "schemaEncoding": mbot_record::json::JSON_SCHEMA_ENCODING,
            })
        })
        .collect();
    json!({ "op": "advertise", "channels": list }).to_string()
}

/// Severity of a `status` message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusLevel {
    Info = 0,
    Warning = 1,
    Error = 2,
}

/// `status`: what the server tells a client about its requests.
pub fn status(level: StatusLevel, message: &str) -> String {
    json!({ "op": "status", "level": level as u8, "message": message }).to_string()
}

/// A client's request for one channel's messages, under an id of its choosing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Subscription {
    pub id: u32,
    pub channel_id: u32,
}

/// What a client asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClientOp {
    Subscribe(Vec<Subscription>),
    Unsubscribe(Vec<u32>),
    /// A request of the protocol that this server does not offer (publishing, parameters,
    /// services...): it advertises no capability for them.
    Unsupported(String),
}

/// Why a client's text message was not understood; sent back to it as a `status` error.
#[derive(Debug, thiserror::Error)]
pub enum ClientMessageError {
    #[error("not a protocol message: {0}")]
    Json(#[from] serde_json::Error),
    #[error("'{op}': {source}")]
    Fields {
        op: String,
        source: serde_json::Error,
    },
}

#[derive(Deserialize)]
struct Op {
    op: String,
}

#[derive(Deserialize)]
struct Subscribe {
    subscriptions: Vec<Subscription>,
}

#[derive(Deserialize)]
#[serde(rename_all = "camelCase")]
struct Unsubscribe {
    subscription_ids: Vec<u32>,
}

/// Parses a client's text message. serde's errors name the field and the column.
pub fn parse_client(text: &str) -> Result<ClientOp, ClientMessageError> {
    let Op { op } = serde_json::from_str(text)?;
    let fields = |source| ClientMessageError::Fields {
        op: op.clone(),
        source,
    };
    Ok(match op.as_str() {
        "subscribe" => {
            let s: Subscribe = serde_json::from_str(text).map_err(fields)?;
            ClientOp::Subscribe(s.subscriptions)
        }
        "unsubscribe" => {
            let u: Unsubscribe = serde_json::from_str(text).map_err(fields)?;
            ClientOp::Unsubscribe(u.subscription_ids)
        }
        _ => ClientOp::Unsupported(op),
    })
}

/// A message-data frame: opcode 0x01, the subscription id (u32) and the log time in ns
/// (u64), little-endian, then the payload.
pub fn message_data(subscription_id: u32, log_time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(MESSAGE_DATA_HEADER + payload.len());
    out.push(MESSAGE_DATA);
    out.extend_from_slice(&subscription_id.to_le_bytes());
    out.extend_from_slice(&log_time_ns.to_le_bytes());
    out.extend_from_slice(payload);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_websocket_subprotocol_is_preferred_and_the_sdk_name_accepted() {
        assert_eq!(
            choose_subprotocol(["foxglove.sdk.v1, foxglove.websocket.v1"]),
            Some(SUBPROTOCOL)
        );
        assert_eq!(
            choose_subprotocol(["foxglove.sdk.v1.1", "foxglove.sdk.v1"]),
            Some(SDK_SUBPROTOCOL)
        );
        // v1.1 references a schema table this server does not keep; a prefix is no match.
        assert_eq!(choose_subprotocol(["foxglove.sdk.v1.1"]), None);
        assert_eq!(choose_subprotocol(["foxglove.websocket"]), None);
        assert_eq!(choose_subprotocol([]), None);
    }

    #[test]
    fn subscriptions_parse_and_bad_ones_name_the_field() {
        let op = parse_client(
            r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":3},{"id":8,"channelId":1}]}"#,
        )
        .unwrap();
        assert_eq!(
            op,
            ClientOp::Subscribe(vec![
                Subscription {
                    id: 7,
                    channel_id: 3
                },
                Subscription {
                    id: 8,
                    channel_id: 1
                },
            ])
        );
        assert_eq!(
            parse_client(r#"{"op":"unsubscribe","subscriptionIds":[7]}"#).unwrap(),
            ClientOp::Unsubscribe(vec![7])
        );
        assert_eq!(
            parse_client(r#"{"op":"getParameters","parameterNames":[]}"#).unwrap(),
            ClientOp::Unsupported("getParameters".into())
        );
        let err = parse_client(r#"{"op":"subscribe","subscriptions":[{"id":1}]}"#)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("'subscribe'") && err.contains("channelId"),
            "{err}"
        );
        let err = parse_client(r#"{"op":"subscribe","subscriptions":[{"id":-1,"channelId":2}]}"#)
            .unwrap_err()
            .to_string();
        assert!(err.contains("column"), "{err}");
        assert!(parse_client("not json").is_err());
        assert!(parse_client(r#"{"channels":[]}"#).is_err());
    }

    #[test]
    fn a_message_data_frame_is_opcode_id_and_time_little_endian_then_payload() {
        let frame = message_data(0x0102_0304, 0x0a0b_0c0d_0e0f_1011, b"{}");
        assert_eq!(
            frame,
            [
                0x01, 0x04, 0x03, 0x02, 0x01, 0x11, 0x10, 0x0f, 0x0e, 0x0d, 0x0c, 0x0b, 0x0a, b'{',
                b'}'
            ]
        );
        assert_eq!(frame.len(), MESSAGE_DATA_HEADER + 2);
    }

    #[test]
    fn advertise_and_server_info_carry_the_protocol_fields() {
        let ch = Channel {
            id: 3,
            topic: "/scan".into(),
            schema_name: "foxglove.LaserScan",
            schema: r#"{"type":"object"}"#.into(),
        };
        let ad: Value = serde_json::from_str(&advertise(&[ch])).unwrap();
        assert_eq!(ad["op"], "advertise");
        assert_eq!(ad["channels"][0]["id"], 3);
        assert_eq!(ad["channels"][0]["encoding"], "json");
        assert_eq!(ad["channels"][0]["schemaEncoding"], "jsonschema");
        assert_eq!(ad["channels"][0]["schema"], r#"{"type":"object"}"#);
        let meta = BTreeMap::from([("robot".to_string(), "r1".to_string())]);
        let info: Value = serde_json::from_str(&server_info("mbot r1", "s", &meta)).unwrap();
        assert_eq!(info["op"], "serverInfo");
        assert_eq!(info["capabilities"], json!([]));
        assert_eq!(info["metadata"]["robot"], "r1");
        let st: Value = serde_json::from_str(&status(StatusLevel::Warning, "x")).unwrap();
        assert_eq!(
            (st["level"].as_u64(), st["message"].as_str()),
            (Some(1), Some("x"))
        );
    }
}
