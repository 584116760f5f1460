//! A formation state from a second source (issue 17): for 30 s every real `SHOAL_FORMATION`
//! gets a forged twin from another `source_id`, same stamp, naming another leader, the ranks
//! reversed and every robot but the new leader faulty. Receivers follow one formation node at
//! a time (`bus::source`): every twin is refused and counted by the planner and each driver,
//! and the mission succeeds as without them.

use std::collections::BTreeMap;

use lcm_types::channels::FORMATION;
use lcm_types::shoal::FormationState;
use lcm_types::Message;

use super::{baseline, fixture, nonzero, run_mission};

const FROM_US: i64 = 20_000_000;
const TO_US: i64 = 50_000_000;

#[test]
fn formation_states_from_a_second_source_are_refused_and_the_mission_succeeds() {
    let base = baseline();
    let modules = base.modules();
    let mut events = Vec::new();
    for e in base
        .log()
        .iter()
        .filter(|e| e.channel == FORMATION.name() && (FROM_US..=TO_US).contains(&e.utime))
    {
        let mut f = FormationState::decode(&e.data).unwrap();
        assert_ne!(f.source_id, 666);
        f.source_id = 666;
        f.ranks.reverse();
        f.leader_id = f.ranks[0];
        f.fault_flags = (0..f.ranks.len())
            .map(|i| {
                if i == 0 {
                    0
                } else {
                    FormationState::FAULT_MOTION
                }
            })
            .collect();
        events.push((e.utime, e.channel.clone(), f.encode().unwrap()));
    }
    let n = events.len() as u64;
    assert!(n > 200, "only {n} formation states in the window");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("second-source.lcmlog");
    std::fs::write(&path, fixture::lcmlog_bytes(&events)).unwrap();

    let mut want = BTreeMap::new();
    for (m, chans) in &modules {
        if chans.iter().any(|c| c == FORMATION.name()) {
            let counter = if m.starts_with("robot-") {
                "formation_foreign_sources"
            } else {
                "foreign_sources"
            };
            want.insert((m.clone(), counter.to_string()), n);
        }
    }
    assert!(want.len() >= 4, "planner and three drivers: {want:?}");

    let run = run_mission(Some(&path));
    run.assert_success("run with a second formation source");
    assert_eq!(run.counters["injected"], n);
    assert_eq!(nonzero(run.errors()), nonzero(want));
}
