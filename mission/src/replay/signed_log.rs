//! Logs recorded from a signed bus (`bus::auth`), e.g. by lcm-logger: their events carry a
//! signature trailer that shoal's strict decoders refuse. [`unsign`] makes them replayable.

use bus::eventlog::LogEvent;

/// What [`unsign`] did to a log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Unsigned {
    /// Events that carried a signature trailer (now removed).
    pub signed: usize,
    /// With a key: events dropped as unsigned, badly signed or replayed, as a keyed module
    /// would have dropped them live.
    pub dropped: usize,
}

/// Makes a log recorded from a signed bus (e.g. by lcm-logger) replayable: every event's
/// signature trailer ([`bus::auth`]) is removed, so the modules see the payloads they saw
/// live. With `key`, each event is verified first and the ones a keyed module would have
/// dropped (unsigned, badly signed, replayed) are dropped; without one, trailers are removed
/// unverified. A log without signatures is left alone either way.
pub fn unsign(events: &mut Vec<LogEvent>, key: Option<&bus::auth::AuthKey>) -> Unsigned {
    let mut u = Unsigned {
        signed: events
            .iter()
            .filter(|e| bus::auth::signed_payload(&e.data).is_some())
            .count(),
        dropped: 0,
    };
    if u.signed == 0 {
        return u;
    }
    let mut verifier = key.cloned().map(bus::auth::Verifier::new);
    events.retain_mut(|e| {
        let payload = match verifier.as_mut() {
            Some(v) => v.verify(&e.channel, &e.data).ok().map(<[u8]>::to_vec),
            None => Some(
                bus::auth::signed_payload(&e.data)
                    .unwrap_or(&e.data)
                    .to_vec(),
            ),
        };
        match payload {
            Some(p) => {
                e.data = p;
                true
            }
            None => {
                u.dropped += 1;
                false
            }
        }
    });
    u
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::auth::{AuthKey, Signer};

    fn ev(channel: &str, data: Vec<u8>) -> LogEvent {
        LogEvent {
            eventnum: 0,
            utime: 0,
            channel: channel.into(),
            data,
        }
    }

    #[test]
    fn trailers_are_removed_verified_with_a_key_and_unchecked_without() {
        let key = AuthKey::from_bytes(&[5; 32]).unwrap();
        let mut s = Signer::new(key.clone(), 1);
        let log = vec![
            ev("A", s.sign("A", b"one", 1)),
            ev("B", s.sign("B", b"two", 2)),
            // Signed for another channel: a bad signature on B.
            ev("B", s.sign("A", b"three", 3)),
            ev("C", b"plain".to_vec()),
        ];
        let mut unchecked = log.clone();
        assert_eq!(
            unsign(&mut unchecked, None),
            Unsigned {
                signed: 3,
                dropped: 0
            }
        );
        let data: Vec<&[u8]> = unchecked.iter().map(|e| e.data.as_slice()).collect();
        assert_eq!(data, [&b"one"[..], b"two", b"three", b"plain"]);

        let mut verified = log.clone();
        assert_eq!(unsign(&mut verified, Some(&key)).dropped, 2);
        let data: Vec<&[u8]> = verified.iter().map(|e| e.data.as_slice()).collect();
        assert_eq!(data, [&b"one"[..], b"two"]);

        // A log without signatures is left alone, key or not.
        let mut plain = vec![ev("C", b"plain".to_vec())];
        assert_eq!(unsign(&mut plain, Some(&key)), Unsigned::default());
        assert_eq!(plain.len(), 1);
    }
}
