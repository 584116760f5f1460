//! `Node` on a live bus via `spawn_node`, and driven directly.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use std::sync::Arc;
use std::time::Duration;

use bus::node::{spawn_node, spawn_node_with_capacity, Node, Outbox};
use bus::{ChannelMatcher, Error, Lcm};
use common::{ping, Ping};
use lcm_types::Message;

const WAIT: Duration = Duration::from_secs(10);

/// Replies to every `Ping` on `PING_<n>` with seq+1 on `PONG`; garbage is counted.
struct Doubler {
    garbage: u64,
}

impl Node for Doubler {
    fn name(&self) -> &str {
        "doubler"
    }
    fn subscriptions(&self) -> Vec<String> {
        // Overlapping on purpose: PING_1 matches both.
        vec!["PING_[0-9]".into(), "PING_1".into()]
    }
    fn on_message(&mut self, channel: &str, data: &[u8], out: &mut Outbox) {
        match Ping::decode(data) {
            Ok(p) => {
                let reply = Ping {
                    seq: p.seq * 2,
                    text: channel.to_owned(),
                };
                out.publish("PONG", &reply);
            }
            Err(_) => {
                self.garbage += 1;
                out.publish_raw("GARBAGE_SEEN", self.garbage.to_be_bytes().to_vec());
            }
        }
    }
    fn named_counters(&self) -> bus::node::NamedCounters {
        vec![("garbage".into(), self.garbage)]
    }
}

#[test]
fn spawned_node_replies_once_per_message() {
    let lcm = Arc::new(Lcm::new("memq://").unwrap());
    let pongs = lcm.subscribe::<Ping>("PONG", 64).unwrap();
    let garbage = lcm.subscribe_raw("GARBAGE_SEEN", 64).unwrap();
    let node = spawn_node(Arc::clone(&lcm), Box::new(Doubler { garbage: 0 })).unwrap();
    assert_eq!(node.name(), "doubler");
    lcm.publish("PING_1", &ping(5)).unwrap();
    lcm.publish_raw("PING_2", b"not a ping").unwrap();
    lcm.publish("PING_3", &ping(21)).unwrap();
    lcm.publish("OTHER", &ping(100)).unwrap();

    let a = pongs.recv_timeout(WAIT).unwrap().msg;
    let b = pongs.recv_timeout(WAIT).unwrap().msg;
    assert_eq!((a.seq, a.text.as_str()), (10, "PING_1"));
    assert_eq!((b.seq, b.text.as_str()), (42, "PING_3"));
    assert_eq!(garbage.recv_timeout(WAIT).unwrap().msg, 1u64.to_be_bytes());
    // PING_1 matched two regexes but was delivered once: no third pong.
    assert!(pongs.recv_timeout(Duration::from_millis(200)).is_err());
    let st = node.stop().unwrap();
    assert_eq!(
        (st.handled, st.published, st.publish_errors, st.dropped),
        (3, 3, 0, 0)
    );
}

#[test]
fn stop_with_counters_returns_the_nodes_own_counters() {
    let lcm = Arc::new(Lcm::new("memq://").unwrap());
    let garbage = lcm.subscribe_raw("GARBAGE_SEEN", 64).unwrap();
    let node = spawn_node(Arc::clone(&lcm), Box::new(Doubler { garbage: 0 })).unwrap();
    for bad in [&b"x"[..], b"not a ping", b""] {
        lcm.publish_raw("PING_4", bad).unwrap();
    }
    for _ in 0..3 {
        garbage.recv_timeout(WAIT).unwrap();
    }
    let (stats, counters) = node.stop_with_counters().unwrap();
    assert_eq!(stats.handled, 3);
    assert_eq!(counters, vec![("garbage".to_string(), 3)]);
}

struct Panicker;

impl Node for Panicker {
    fn name(&self) -> &str {
        "panicker"
    }
    fn subscriptions(&self) -> Vec<String> {
        vec!["BOOM".into()]
    }
    fn on_message(&mut self, _: &str, _: &[u8], _: &mut Outbox) {
        panic!("node bug");
    }
}

#[test]
fn node_panic_is_reported_not_propagated() {
    let lcm = Arc::new(Lcm::new("memq://").unwrap());
    let node = spawn_node(Arc::clone(&lcm), Box::new(Panicker)).unwrap();
    lcm.publish_raw("BOOM", b"").unwrap();
    let deadline = std::time::Instant::now() + WAIT;
    while !node.is_finished() && std::time::Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    match node.stop() {
        Err(Error::NodePanicked { name, message }) => {
            assert_eq!(name, "panicker");
            assert!(message.contains("node bug"));
        }
        other => panic!("expected NodePanicked, got {other:?}"),
    }
    // The bus is unaffected.
    let sub = lcm.subscribe_raw("AFTER", 4).unwrap();
    lcm.publish_raw("AFTER", b"ok").unwrap();
    assert_eq!(sub.recv_timeout(WAIT).unwrap().msg, b"ok");
}

/// Publishes nothing useful: one bad channel and one encode error per message.
struct BadPublisher;

impl Node for BadPublisher {
    fn name(&self) -> &str {
        "bad"
    }
    fn subscriptions(&self) -> Vec<String> {
        vec!["IN".into()]
    }
    fn on_message(&mut self, _: &str, data: &[u8], out: &mut Outbox) {
        assert!(!out.publish_raw("", data.to_vec()));
        let bad = Ping {
            seq: 1,
            text: "a\0b".into(),
        };
        assert!(!out.publish("OUT", &bad));
        assert!(out.publish_raw("OUT", data.to_vec()));
    }
}

#[test]
fn outbox_rejections_are_counted() {
    let lcm = Arc::new(Lcm::new("memq://").unwrap());
    let out = lcm.subscribe_raw("OUT", 8).unwrap();
    let node = spawn_node_with_capacity(Arc::clone(&lcm), Box::new(BadPublisher), 4).unwrap();
    lcm.publish_raw("IN", b"x").unwrap();
    assert_eq!(out.recv_timeout(WAIT).unwrap().msg, b"x");
    let st = node.stop().unwrap();
    assert_eq!((st.handled, st.published, st.outbox_rejected), (1, 1, 2));
}

#[test]
fn dropping_the_handle_stops_a_subscribed_idle_node() {
    let lcm = Arc::new(Lcm::new("memq://").unwrap());
    let node = spawn_node(Arc::clone(&lcm), Box::new(Doubler { garbage: 0 })).unwrap();
    drop(node); // must not hang
                // Its subscription is gone: PING_1 now has no subscriber (memq drops it, nothing queued).
    let pongs = lcm.subscribe::<Ping>("PONG", 4).unwrap();
    lcm.publish("PING_1", &ping(1)).unwrap();
    assert!(pongs.recv_timeout(Duration::from_millis(200)).is_err());
}

#[test]
fn node_driven_directly_with_matcher() {
    let mut node = Doubler { garbage: 0 };
    let matcher = ChannelMatcher::new(&node.subscriptions()).unwrap();
    let mut out = Outbox::new();
    for (ch, msg) in [("PING_1", ping(1)), ("PING_9", ping(2)), ("PONG", ping(3))] {
        if matcher.matches(ch) {
            node.on_message(ch, &msg.encode().unwrap(), &mut out);
        }
    }
    let sent: Vec<(String, i64)> = out
        .drain()
        .into_iter()
        .map(|(c, d)| (c, Ping::decode(&d).unwrap().seq))
        .collect();
    assert_eq!(sent, [("PONG".to_string(), 2), ("PONG".to_string(), 4)]);
    assert!(out.is_empty());
}
